// Alignment of the camera to the mirror (the paper's Fig. 7, automated): estimates with Ceres
// the misplacement of the camera (its centre's offset from F', mm, and its tilt about x and y,
// in the convention of calib/alignment_model.h, the sim's) from what one frame shows:
//   - the rim: its edge points (or, as before, a fitted ellipse);
//   - the camera's own reflection: the edge points of the dark disc (calib/reflection_disc.h),
//     the image of the camera body's outline, whose radius is estimated with the rest (a
//     nuisance: the lab rarely knows it to a tenth of a millimetre);
//   - an alignment target: pixels of features at known finite positions in the mirror frame
//     (board corners, marks), or at known directions.
// K, the mirror and the lens's distortion are held at their calibrated values.
//
// What is observable (measured in alignment_test.cc): the rim alone fixes the axial offset
// (its size) and one combination of lateral offset and tilt per axis (its centre); it cannot
// tell a lateral shift from a tilt, whose image effects differ only at second order. The
// disc's centre sees that combination with another lever arm, but only just (the two differ
// by ~2 % per mm: on the sim it narrows the valley to ~0.08 mm, as far as the camera's body is
// the model's disc about the lens centre); a target at known positions pins the rest, through
// the direction in which the misplaced camera sees each point. The covariance says how well
// each is determined; check it before acting.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "calib/alignment_model.h"
#include "calib/rim_ellipse_fit.h"
#include "geometry/lens_distortion.h"

namespace omnipolar {

struct AlignmentObservations {
  std::optional<Ellipse> rim;       // the fitted rim (a circle is an ellipse with equal axes)
  RowMatrixX2d rim_points;          // (N, 2) rim edge points; used instead of `rim` when given
  RowMatrixX2d disc_points;         // (M, 2) edge points of the camera's reflection
  RowMatrixX2d feature_pixels;      // (N, 2) detected features
  RowMatrixX3d feature_directions;  // (N, 3) their scene directions in F (any length)
  RowMatrixX2d target_pixels;       // (K, 2) detected target features
  RowMatrixX3d target_points;       // (K, 3) their known positions in F (mm)
  double rim_sigma_px = 0.05;       // weights: the expected error of each
  double disc_sigma_px = 0.1;
  double feature_sigma_px = 0.3;
  double target_sigma_px = 0.2;
  RadTan distortion{};  // the lens's (known), or the start of its estimate
  // Estimate the lens's distortion (k1, k2, p1, p2) jointly with the misplacement, from
  // `distortion` (a lens no one has calibrated yet). Needs target points: the rim and the disc
  // alone leave the radial terms against the axial offset (both change the rim's size).
  bool fit_distortion = false;
  double camera_radius_mm = 0.0;  // the start of the camera body's radius; 0: 2e tan(12 deg)
  // A Gaussian prior about `start` with these sigmas (offset mm, tilt rad; 0: none): keeps a
  // search that the data leave open (the rim's valley of shift against tilt) short, and the
  // covariance then says the prior was all there was in that direction.
  Eigen::Matrix<double, 5, 1> prior_sigma = Eigen::Matrix<double, 5, 1>::Zero();
  int max_iterations = 50;
};

struct AlignmentResult {
  Misplacement misplacement;
  // Covariance of (offset x, y, z [mm], tilt x, y [rad]), marginal over the camera radius;
  // infinite diagonal entries where the data do not determine a parameter. Each kind of
  // observation's weights are scaled down when its residuals exceed its sigma (never up).
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
  double camera_radius_mm = 0.0;  // estimated when disc points are given, else the start
  RadTan distortion{};            // the fitted lens (fit_distortion), else the one given
  // Covariance of (k1, k2, p1, p2) when fitted (marginal over everything else), else zero; the
  // misplacement's covariance is then marginal over the lens too.
  Eigen::Matrix4d distortion_covariance = Eigen::Matrix4d::Zero();
  double rim_rms_px = 0.0, disc_rms_px = 0.0, feature_rms_px = 0.0, target_rms_px = 0.0;
  bool usable = false;
  std::string message;  // Ceres' summary line
};

// Throws std::invalid_argument for a camera MisplacedCamera refuses, inconsistent shapes, bad
// sigmas, or too few observations (the rim, or at least 3 features or target points; with
// fit_distortion at least 3 target points).
AlignmentResult Align(const Camera& nominal, const AlignmentObservations& observations,
                      const Misplacement& start = {});

// What the assembler should do to undo the misplacement, in mm and degrees ("move the camera
// 0.40 mm towards the mirror"), skipping corrections below the tolerances; a component whose
// 2 sigma exceeds its tolerance is reported as not determined instead, never as a move. Axes
// are the mirror frame's (z along the mirror axis, from the camera towards the mirror).
std::vector<std::string> AlignmentAdvice(const AlignmentResult& result, double tolerance_mm = 0.1,
                                         double tolerance_deg = 0.05);

}  // namespace omnipolar
