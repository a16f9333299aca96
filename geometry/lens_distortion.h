// Radial-tangential lens distortion (OpenCV's k1, k2, p1, p2; the omnidir and Kalibr "radtan"
// convention) on normalised image coordinates (x, y), before K:
//   r2 = x^2 + y^2,  s = 1 + k1 r2 + k2 r2^2
//   x_d = x s + 2 p1 x y + p2 (r2 + 2 x^2)
//   y_d = y s + p1 (r2 + 2 y^2) + 2 p2 x y
// Distort is templated on the scalar so that Ceres Jets pass through it. Undistort inverts it by
// Newton's method on the 2x2 Jacobian; it fails (returns false) where the map folds over (the
// Jacobian's determinant is not positive along the way) or does not converge, so a point beyond
// the lens's valid field is never given a wrong ray.
//
// Thread: pure functions.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cmath>

namespace omnipolar {

// (k1, k2, p1, p2); all zero is no distortion.
using RadTan = std::array<double, 4>;

inline bool IsZero(const RadTan& d) { return d[0] == 0 && d[1] == 0 && d[2] == 0 && d[3] == 0; }

template <typename T, typename P>
void Distort(const P* d, const T& x, const T& y, T* x_d, T* y_d) {
  const T r2 = x * x + y * y;
  const T s = T(1) + d[0] * r2 + d[1] * r2 * r2;
  *x_d = x * s + T(2) * d[2] * x * y + d[3] * (r2 + T(2) * x * x);
  *y_d = y * s + d[2] * (r2 + T(2) * y * y) + T(2) * d[3] * x * y;
}

// d(x_d, y_d) / d(x, y).
inline Eigen::Matrix2d DistortJacobian(const double* d, double x, double y) {
  const double r2 = x * x + y * y;
  const double s = 1.0 + d[0] * r2 + d[1] * r2 * r2;
  const double ds = d[0] + 2.0 * d[1] * r2;  // ds/d(r2)
  Eigen::Matrix2d J;
  J(0, 0) = s + 2.0 * x * x * ds + 2.0 * d[2] * y + 6.0 * d[3] * x;
  J(0, 1) = 2.0 * x * y * ds + 2.0 * d[2] * x + 2.0 * d[3] * y;
  J(1, 0) = 2.0 * x * y * ds + 2.0 * d[2] * x + 2.0 * d[3] * y;
  J(1, 1) = s + 2.0 * y * y * ds + 6.0 * d[2] * y + 2.0 * d[3] * x;
  return J;
}

// The undistorted (x, y) whose distortion is (x_d, y_d), to rounding (~1e-15 relative).
inline bool Undistort(const double* d, double x_d, double y_d, double* x, double* y) {
  constexpr int kMaxIterations = 30;
  const Eigen::Vector2d target(x_d, y_d);
  Eigen::Vector2d p = target;  // the distortion is small: start from the distorted point
  for (int k = 0; k < kMaxIterations; ++k) {
    Eigen::Vector2d f;
    Distort(d, p.x(), p.y(), &f.x(), &f.y());
    const Eigen::Matrix2d J = DistortJacobian(d, p.x(), p.y());
    if (!(J.determinant() > 0.0)) return false;  // folded over: outside the valid field
    const Eigen::Vector2d step = J.inverse() * (f - target);
    p -= step;
    if (!p.allFinite()) return false;
    if (step.norm() <= 1e-15 * (1.0 + p.norm())) {
      Distort(d, p.x(), p.y(), &f.x(), &f.y());
      if ((f - target).norm() > 1e-12 * (1.0 + target.norm())) return false;
      *x = p.x();
      *y = p.y();
      return true;
    }
  }
  return false;
}

}  // namespace omnipolar
