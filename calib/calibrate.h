// Calibration of every camera model from views of a planar checkerboard: K, the mirror
// parameter(s), the lens tilt Rc and optional radial-tangential lens distortion, together with
// the board poses, by robust least squares on the reprojection error (Ceres).
//
// What the images determine, and the gauge fixed here:
// - The mirror's scale is not observable (all lengths of mirror and camera scale together and
//   the pixels do not move): hyperbolic / elliptic estimate b with a = mirror_scale_mm held;
//   parabolic holds b = mirror_scale_mm (only f b is observable, absorbed in K).
// - A turn of Rc about the mirror axis is absorbed by the board poses: Rc has two parameters,
//   the tilt about x and y. The parabolic (orthographic) and unified models have no tilt.
// - The unified model (OpenCV omnidir) estimates xi and K with skew.
// - A hyperbolic and an elliptic mirror of the same xi give the same images (model_conversion.h):
//   the choice between them is not observable; both fits agree in K, Rc and the residuals.
// Start: a unified camera whose focal length is searched on a grid, scored by the reprojection
// error of each view's linear (DLT) board pose; a unified fit; for a mirror model the exact
// conversion of model_conversion.h; then the model's own fit. This runs from xi = 1 and, unless
// `initial` is given, from further xi (calibrate_fit.h); the lowest objective wins, as the
// xi / focal length / distortion valley of real sets has several minima.
//
// Thread: Calibrate is reentrant (no shared state).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calib/board_pose.h"
#include "geometry/camera.h"

namespace omnipolar {

enum class CalibrationLoss { kSquared, kHuber, kCauchy };
enum class LensDistortion { kNone, kRadTan };  // radtan: OpenCV's k1, k2, p1, p2

// The mirror's rim in the images: the circle of rim_radius_mm about the axis on the mirror (its
// data sheet, in the gauge of mirror_scale_mm) is imaged on the circle fitted to its edge
// (calib/rim_fit.h). Board views of an omnidirectional camera leave the principal point open to
// ~0.5 px (a shift of it is nearly a turn of the camera, which the board poses absorb) and with
// it the elevation of every ray to ~0.1 deg; the rim is fixed to the camera, so it pins them.
struct RimObservation {
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();
  double radius_px = 0.0;
  double rim_radius_mm = 0.0;
};

struct CalibrationOptions {
  ModelId model = ModelId::kUnified;
  int image_width = 0, image_height = 0;  // px; the default principal point is the centre
  // A starting camera of any model (replaces the grid search); its mirror scale is kept when it
  // is of the calibrated model and mirror_scale_mm is not set.
  std::optional<Camera> initial;
  // The gauge: a (hyperbolic, elliptic) or b (parabolic) in mm; default 1 mm without `initial`.
  std::optional<double> mirror_scale_mm;
  CalibrationLoss loss = CalibrationLoss::kHuber;
  // Residual norm (px) where the robust loss leaves the quadratic: a corner detector's errors
  // are below ~1 px, so residuals past it are treated as outliers.
  double loss_scale_px = 1.0;
  LensDistortion distortion = LensDistortion::kNone;
  bool fix_skew = false;
  bool fix_tilt = false;         // hold Rc = I (hyperbolic, elliptic)
  std::optional<double> fix_xi;  // unified only: hold xi at this value
  // Mirror models only, with mirror_scale_mm (or an initial camera of the model): the rim joins
  // the fit's last stage (kRimSamples residuals, in px, beside the corners).
  std::optional<RimObservation> rim;
  int max_iterations = 200;
  // Throws std::invalid_argument naming the bad field.
  void Check() const;
};

// One view: the board's corners (N, 3) in mm on the plane Z = 0, and their detected pixels
// (N, 2). An empty corners_px means the detection failed; NaN rows are undetected corners.
struct BoardView {
  RowMatrixX3d board_mm;
  RowMatrixX2d corners_px;
};

struct CalibrationResult {
  Camera camera = UnifiedCamera(1.0, Eigen::Matrix3d::Identity());  // with its distortion
  Eigen::Vector4d distortion = Eigen::Vector4d::Zero();  // k1, k2, p1, p2: camera.distortion()
  double rms_px = 0.0;  // over every corner of the used views, without the robust loss
  // With options.rim: the RMS (px) of the imaged rim's distance from the fitted circle; else NaN.
  double rim_rms_px = std::numeric_limits<double>::quiet_NaN();
  // One entry per input view; NaN / nullopt for rejected views.
  std::vector<double> per_view_rms_px;
  std::vector<std::optional<BoardPose>> poses;
  std::vector<std::pair<int, std::string>> rejected;  // (view index, reason)
  // Covariance of the free intrinsics, in the order of parameter_names (px, mm, rad), scaled by
  // the residual variance sum(r^2) / (residuals - parameters); empty when rank deficient.
  Eigen::MatrixXd covariance;
  std::vector<std::string> parameter_names;
  int corners_used = 0;
  int iterations = 0;
  bool converged = false;
  std::string solver_message;
};

// Throws std::invalid_argument for inconsistent input (a view whose board and corner counts
// differ, a non-planar board, bad options) or when no view is left to calibrate from.
CalibrationResult Calibrate(const std::vector<BoardView>& views, const CalibrationOptions& options);

}  // namespace omnipolar
