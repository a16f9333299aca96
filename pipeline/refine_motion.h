// Refinement of the relative motion of two central catadioptric cameras (docs/design.md §6): the
// motion (R, unit t) that minimises the Sampson error in pixels (refine_sampson.h) over the
// given correspondences, with the covariance of the result.
//
// Conventions (docs/design.md §2): X2 = R (X1 - t), E = R [t]x; t is the direction of camera 2's
// centre in F1 (the baseline length is not observable from two views). R lives on SO(3)
// (Ceres' QuaternionManifold), t on the unit sphere (SphereManifold<3>), so the problem has the
// five degrees of freedom of E and no gauge to fix.
//
// The covariance is the Gauss-Newton one, sigma^2 (J^T J)^-1 on the 5-D tangent space at the
// solution, computed by ceres::Covariance (with the robust loss applied, so down-weighted pairs
// count as less information). Its coordinates, in this order:
//   omega (3, rad): the rotation error as a rotation vector in F2, R_est = exp([omega]x) R;
//   delta (2, rad): the translation-direction error in the orthonormal tangent basis B (3x2) at
//                   t, t_est ~ t + B delta, so |delta| is the angle between the directions.
// sigma is `sigma_px` when given; otherwise it is estimated from the residuals (see below).
//
// Thread safety: RefineMotion is a pure function of its arguments; calls may run in parallel.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "geometry/camera.h"
#include "geometry/essential.h"

namespace omnipolar {

enum class RefineLoss {
  kNone,    // least squares: the maximum-likelihood answer when every pair is an inlier
  kHuber,   // quadratic below loss_scale_px, linear above: tolerates a few missed outliers
  kCauchy,  // log growth above loss_scale_px: stronger against outliers, less convex
};

struct RefineOptions {
  RefineLoss loss = RefineLoss::kNone;
  double loss_scale_px = 1.0;  // residual (px) where the robust loss leaves the quadratic
  // Known pixel noise (standard deviation per coordinate) for the covariance. When absent, it
  // is estimated: sqrt(sum r^2 / (N - 5)) without a loss (the unbiased estimate, N > 5), and
  // 1.4826 * median |r| with a robust loss (insensitive to the outliers the loss is there for).
  std::optional<double> sigma_px;
  int max_iterations = 50;  // Levenberg-Marquardt iterations, at most
  // Inlier selection (off when absent). Given k, the pairs are re-selected after each fit: a
  // pair is kept when its leave-one-out residual is below k sigma (sigma_px, or 1.4826 median
  // |r| of the pairs in the fit), and the motion is refitted on the kept pairs until the set
  // stops changing (at most max_selection_rounds fits). The leave-one-out residual r / (1 - h),
  // h the pair's leverage, is what matters: one outlier of high leverage (a pair that alone
  // pins a direction of the motion, e.g. in the sparse high-resolution part of a mirror) pulls
  // the fit onto itself and leaves a small residual, but not a small leave-one-out residual.
  // Pairs left out of the fit are judged by their plain residual, so a pair a robust estimator
  // missed comes back. A kept pair must also be physical: its rays meet in front of both
  // cameras, unless they are parallel within k sigma of their angular noise (a point at
  // infinity). Random outliers that happen to lie on the epipolar surface often fail this, and
  // they are the dangerous ones: their parallax is large, so they carry high leverage.
  std::optional<double> inlier_threshold_sigma;
  int max_selection_rounds = 5;
  void Check() const;  // throws std::invalid_argument on an impossible option
};

struct RefinedMotion {
  Motion motion;      // R and unit t
  Eigen::Matrix3d E;  // R [t]x with the unit t (singular values 1, 1, 0)
  // In the coordinates of the header comment; NaN when J^T J is singular (degenerate data).
  Eigen::Matrix<double, 5, 5> covariance;
  Eigen::Matrix<double, 3, 2> translation_basis;  // B, orthonormal columns orthogonal to t
  double sigma_px = 0.0;                          // the noise the covariance is scaled by
  // Predicted RMS of the rotation angle error, sqrt(trace of the omega block), and of the angle
  // between the estimated and true translation directions, sqrt(trace of the delta block).
  double sigma_rotation_deg = 0.0;
  double sigma_translation_deg = 0.0;
  Eigen::VectorXd residuals_px;  // signed Sampson error of each pair at the solution
  // Leverage h of each pair in the final fit (0 for pairs outside it): h = w j^T (J^T W J)^-1 j
  // with j the pair's residual gradient on the tangent space and w its robust-loss weight;
  // the leverages of the fitted pairs sum to 5.
  Eigen::VectorXd leverage;
  std::vector<bool> inliers;  // the pairs in the final fit (all without selection)
  int num_inliers = 0;
  int selection_rounds = 0;  // fits made by the inlier selection (0 without it)
  double cost = 0.0;         // Ceres' final cost: 1/2 sum of rho(r^2), px^2
  int iterations = 0;        // Levenberg-Marquardt steps taken
  bool converged = false;    // a convergence tolerance was met (not the cap)
  double time_ms = 0.0;      // wall time of the solve and the covariance
};

// Refines `initial` (R a rotation, t of unit norm) over the pairs u1[i] <-> u2[i] (pixels).
// `initial_inliers` (one flag a pair, >= 5 set; all pairs when null) are the pairs of the first
// fit, e.g. a robust estimator's inliers among all the matches: without selection they are the
// only pairs used, with it the others may join (residuals are reported for every pair).
// With inlier selection, the selection stops before it would keep fewer than 6 pairs.
// Throws std::invalid_argument on mismatched counts, fewer than 5 (initial) pairs, non-finite
// input, a non-rotation R, t not of unit norm (to 1e-6), an invalid option or a pixel that is
// not on its mirror (the message names the row).
RefinedMotion RefineMotion(const Motion& initial, const Eigen::Ref<const RowMatrixX2d>& u1,
                           const Eigen::Ref<const RowMatrixX2d>& u2, const Camera& cam1,
                           const Camera& cam2, const RefineOptions& options = {},
                           const std::vector<bool>* initial_inliers = nullptr);

}  // namespace omnipolar
