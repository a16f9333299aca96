// Geometric ellipse fit: minimises the orthogonal distances of the points to the ellipse
// x(t) = c + S (cos t, sin t), S symmetric positive definite (any ellipse has this form; unlike
// (a, b, angle) it has no singularity at a circle). Each iteration finds every point's foot
// t_i by Newton's method and takes a Levenberg-Marquardt step in the 5 parameters with the
// reduced Jacobian d dist_i / dp = -n_i . dx/dp (t_i held: the distance is stationary in t).
#pragma once

#include <Eigen/Core>
#include <optional>

#include "calib/rim_circle_fit.h"

namespace omnipolar {

struct Ellipse {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double semi_major = 0.0, semi_minor = 0.0;  // px
  double angle_rad = 0.0;  // of the major axis from +u towards +v, in (-pi/2, pi/2]
};

struct EllipseFit {
  Ellipse ellipse;
  // Covariance of (cx, cy, s11, s12, s22) in px^2, from the weighted residuals (N - 5 dof).
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
  double rms_px = 0.0;
  int iterations = 0;
};

// Orthogonal (signed, positive outside) distance of p from the ellipse c + S (cos t, sin t);
// *t_foot receives the foot's parameter.
double EllipseDistance(const Eigen::Vector2d& c, const Eigen::Matrix2d& S, const Eigen::Vector2d& p,
                       double* t_foot);

// Fit from a circle (the geometric circle fit is the natural start). nullopt for < 6 points or
// when the fit degenerates.
std::optional<EllipseFit> GeometricEllipseFit(const Eigen::Ref<const RowMatrixX2d>& points,
                                              const Circle& start, double huber_px,
                                              int max_iterations = 30);

}  // namespace omnipolar
