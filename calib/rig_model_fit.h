// The rig model of a rail + turntable bench from the camera's own motions: a hand-eye
// calibration (AX = XB), refined jointly with Ceres, with the covariance of every parameter
// (docs/design.md §4).
//
// The rig (omnipolar.rig.model's chain, base first): a rail of unit direction d carries a
// turntable of unit axis a through the point p, which carries the camera. At rail s (mm) and
// turntable theta (rad) the camera's pose (camera -> base) is
//   R(s, theta) = Rot(a, theta) Rc,   F(s, theta) = s d + p + Rot(a, theta) (F0 - p),
// where Rc and F0 are the camera's rotation and viewpoint at the zero pose. For a pair of
// frames i -> j the rig predicts the camera motion (X_j = R_ij (X_i - t_ij)):
//   R_ij = R_j^T R_i,   t_ij ~ R_i^T (F_j - F_i),
// which is AX = XB with A the motion the images give, B the turntable's, X = (Rc, F0): the
// rail enters B through d. The images give t_ij as a direction only; the rail's readings (mm)
// give the scale.
//
// What the motions determine, and so what is fitted (six parameters, in this order):
//   viewpoint_offset_mm                  r: F0's distance from the turntable axis;
//   camera_rotation_{radial,tangential,axial}  Rc, as a rotation vector in the gauge frame;
//   rail_{azimuth,tilt}                  d: its turn about the turntable axis and its
//                                        elevation out of the plane normal to the axis.
// What no motion can determine, held from `RigGauge` (it defines the base frame): the turntable
// axis and its point; the direction about the axis in which F0 lies from it (turning the whole
// rig about the axis changes no motion); F0's height along the axis.
//
// Gauge frame: x = the viewpoint's direction from the axis (`RigGauge::viewpoint_direction`,
// made normal to the axis), z = the axis, y = z x x. In it F0 - p = (r, 0, h).
//
// Method: the axis in the camera frame from the pairs the turntable turned (each rotation's
// axis is +-Rc^T a); then d and F0 in the camera frame from the homogeneous linear equations
// t_ij x (predicted t_ij) = 0, normalised by |d| = 1 (this is where the rail gives the scale);
// then Levenberg-Marquardt on all six, each pair's residuals whitened by its own covariance:
// rotation log(R_ij,measured R_ij,predicted^T) (3, the pipeline's omega) and the difference of
// the unit translations (3), under a Huber loss. A first fit gives the variance factor by which
// all pairs' covariances are then scaled (the pipeline's sigmas are right up to a common
// factor, e.g. the sim's rendering): the median of the pairs' chi-square over chi-square(5)'s,
// which a few wild pairs cannot inflate. The second fit is the answer; its covariance comes
// from ceres::Covariance on the six tangent coordinates:
//   viewpoint_offset_mm (mm);
//   camera rotation (rad): Rc_true = G exp([omega]x) G^T Rc, omega in the gauge frame G;
//   rail (rad): d_true ~ d + azimuth u + tilt v, u = normalize(a x d), v = d x u.
//
// Degenerate data are named, not answered: fewer than three distinct rig positions, a
// turntable that never turned (nothing relative to its axis is determined), a rail that never
// moved (no scale, no rail direction), or any other rank-deficient set (the parameters the
// Jacobian's null space involves) return `determined = false` with the parameters listed.
//
// Thread safety: FitRigModel is a pure function of its arguments.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

namespace omnipolar {

inline constexpr int kRigModelParameters = 6;
// The fitted parameters' names, in the order of RigModelFit::covariance.
inline const std::array<std::string, kRigModelParameters> kRigModelParameterNames = {
    "viewpoint_offset_mm",   "camera_rotation_radial", "camera_rotation_tangential",
    "camera_rotation_axial", "rail_azimuth",           "rail_tilt"};

// One pair of frames: the rig's readings at both and the camera motion the pipeline measured.
struct RigMotionPair {
  double rail_a_mm = 0.0, turntable_a_rad = 0.0;
  double rail_b_mm = 0.0, turntable_b_rad = 0.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // X_b = R (X_a - t), a rotation
  Eigen::Vector3d t = Eigen::Vector3d::UnitX();     // unit: the direction of b's centre in a
  // Covariance (rad^2) of the rotation error omega, R_measured = exp([omega]x) R_true.
  Eigen::Matrix3d rotation_covariance = Eigen::Matrix3d::Identity() * 1e-6;
  double sigma_translation_rad = 1e-2;  // RMS angle of t's error (both tangent directions)
};

// What the motions cannot tell, fixed by the caller (from the prior rig model): base frame.
struct RigGauge {
  Eigen::Vector3d turntable_axis = Eigen::Vector3d::UnitZ();  // unit, base frame
  Eigen::Vector3d turntable_point_mm = Eigen::Vector3d::Zero();
  // Where F0 lies from the axis at turntable 0 (its component along the axis is dropped).
  Eigen::Vector3d viewpoint_direction = Eigen::Vector3d::UnitX();
  double viewpoint_height_mm = 0.0;  // F0 - p along the axis
};

struct RigModelFitOptions {
  double huber_scale = 3.0;  // whitened residual (sigmas) where the loss leaves the quadratic
  int max_iterations = 100;
  // Smallest motions that count as the axis having moved (for the degeneracy checks and the
  // rotation-axis initialisation).
  double min_turntable_step_rad = 1e-3;
  double min_rail_step_mm = 1e-3;
  // Column-scaled Jacobian singular values below this fraction of the largest are a null space.
  double rank_tolerance = 1e-8;
  void Check() const;  // throws std::invalid_argument
};

struct RigModelFit {
  bool determined = false;
  // When not determined: the parameters (kRigModelParameterNames) the data cannot fix, and why.
  std::vector<std::string> undetermined;
  std::string message;

  double viewpoint_offset_mm = 0.0;
  Eigen::Vector3d viewpoint_mm = Eigen::Vector3d::Zero();         // F0, base frame
  Eigen::Matrix3d camera_rotation = Eigen::Matrix3d::Identity();  // Rc, camera -> base
  Eigen::Vector3d rail_direction = Eigen::Vector3d::UnitX();      // d, unit, base frame
  Eigen::Matrix<double, kRigModelParameters, kRigModelParameters> covariance =
      Eigen::Matrix<double, kRigModelParameters, kRigModelParameters>::Zero();
  Eigen::Matrix<double, kRigModelParameters, 1> sigma =
      Eigen::Matrix<double, kRigModelParameters, 1>::Zero();  // sqrt of the diagonal
  double variance_factor = 1.0;            // how much the pairs' covariances were scaled (>0)
  double rms_rotation_residual_deg = 0.0;  // measured vs fitted rig, over the pairs
  double rms_translation_residual_deg = 0.0;
  int num_pairs = 0;
  int iterations = 0;
};

// Fits the rig model to `pairs`. Throws std::invalid_argument on malformed input (a non-unit
// t, a non-rotation R, a covariance that is not positive definite, NaN, a gauge direction along
// the axis); degenerate but well-formed data return determined = false.
RigModelFit FitRigModel(const std::vector<RigMotionPair>& pairs, const RigGauge& gauge,
                        const RigModelFitOptions& options = {});

}  // namespace omnipolar
