// Radial-tangential lens distortion (OpenCV's k1, k2, p1, p2; the omnidir and Kalibr "radtan"
// convention) on normalised image coordinates (x, y), before K:
//   r2 = x^2 + y^2,  s = 1 + k1 r2 + k2 r2^2
//   x_d = x s + 2 p1 x y + p2 (r2 + 2 x^2)
//   y_d = y s + p1 (r2 + 2 y^2) + 2 p2 x y
// Distort is templated on the scalar so that Ceres Jets pass through it. Undistort inverts it by
// Newton's method on the 2x2 Jacobian, kept inside the valid field; it fails (returns false)
// where no point of the field distorts to the given one or it does not converge, so a point
// beyond the lens's valid field is never given a wrong ray.
//
// The valid field of a lens (what Camera images through it) is the disc inside the radial fold,
// r^2 < RadialFoldRadius2(d), where the radial profile r s(r) stops growing, less any point where
// the Jacobian's determinant is not positive (the tangential terms can fold the map a little
// inside that disc): there the map is one-to-one, so every distorted point has one ray.
//
// Thread: pure functions.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <limits>

namespace omnipolar {

// (k1, k2, p1, p2); all zero is no distortion.
using RadTan = std::array<double, 4>;

inline bool IsZero(const RadTan& d) { return d[0] == 0 && d[1] == 0 && d[2] == 0 && d[3] == 0; }

// The scalar part of a double or of a Ceres Jet (duck-typed on its member `a`, so that geometry
// needs no Ceres header).
inline double ValueOf(double x) { return x; }
template <typename Jet>
double ValueOf(const Jet& x) {
  return x.a;
}

// The squared radius r^2 (undistorted, normalised) of the radial fold: the smallest r > 0 where
// d(r s(r))/dr = 1 + 3 k1 r^2 + 5 k2 r^4 vanishes; infinity when it never does.
inline double RadialFoldRadius2(const RadTan& d) {
  const double a = 5.0 * d[1], b = 3.0 * d[0];  // a q^2 + b q + 1 = 0 in q = r^2
  constexpr double kNone = std::numeric_limits<double>::infinity();
  if (a == 0.0) return b < 0.0 ? -1.0 / b : kNone;
  const double disc = b * b - 4.0 * a;
  if (disc < 0.0) return kNone;  // no real root: the derivative stays positive
  // Both roots without cancellation: q1 = t / a, q2 = 1 / t.
  const double t = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double fold = kNone;
  for (const double q : {t / a, 1.0 / t}) {
    if (q > 0.0 && q < fold) fold = q;
  }
  return fold;
}

template <typename T, typename P>
void Distort(const P* d, const T& x, const T& y, T* x_d, T* y_d) {
  const T r2 = x * x + y * y;
  const T s = T(1) + d[0] * r2 + d[1] * r2 * r2;
  *x_d = x * s + T(2) * d[2] * x * y + d[3] * (r2 + T(2) * x * x);
  *y_d = y * s + d[2] * (r2 + T(2) * y * y) + T(2) * d[3] * x * y;
}

// The distortion of a lens point w = (c_x, c_y) / c_z given in units of `scale` times the
// normalised coordinates (mirror_models.h, LensScale: 1, or b mm for the orthographic lens):
// w_d = scale * Distort(w / scale).
template <typename T, typename P>
void DistortScaled(const P* d, const T& scale, const T& wx, const T& wy, T* wx_d, T* wy_d) {
  T x_d, y_d;
  Distort(d, wx / scale, wy / scale, &x_d, &y_d);
  *wx_d = scale * x_d;
  *wy_d = scale * y_d;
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

// The undistorted (x, y) whose distortion is (x_d, y_d), to rounding (~1e-15 relative), found
// inside the valid field. Newton's method with backtracking: a step is shortened until it stays
// in the field and lowers the residual, so that near the fold, where the Jacobian is nearly
// singular, the iteration neither jumps past the fold nor to another root. False when no point
// of the field distorts to (x_d, y_d) (beyond the fold's image) or it does not converge.
inline bool Undistort(const double* d, double x_d, double y_d, double* x, double* y) {
  constexpr int kMaxIterations = 100, kMaxHalvings = 40;
  const double fold2 = RadialFoldRadius2({d[0], d[1], d[2], d[3]});
  const auto inside = [&](const Eigen::Vector2d& p) {
    return p.squaredNorm() < fold2 && DistortJacobian(d, p.x(), p.y()).determinant() > 0.0;
  };
  const auto residual = [&](const Eigen::Vector2d& p) {
    Eigen::Vector2d f;
    Distort(d, p.x(), p.y(), &f.x(), &f.y());
    return Eigen::Vector2d(f - Eigen::Vector2d(x_d, y_d));
  };
  const Eigen::Vector2d target(x_d, y_d);
  // The distortion is small: start from the distorted point, or from the centre of the field.
  Eigen::Vector2d p = inside(target) ? target : Eigen::Vector2d::Zero();
  Eigen::Vector2d f = residual(p);
  for (int k = 0; k < kMaxIterations; ++k) {
    const Eigen::Vector2d step = DistortJacobian(d, p.x(), p.y()).inverse() * f;
    if (!step.allFinite()) return false;
    // Converged: the step is at rounding, or the residual is at its floor of a few ulps (near
    // the fold the Jacobian is nearly singular and the last steps swing about the root).
    constexpr double kUlp = std::numeric_limits<double>::epsilon();
    if (step.norm() <= 1e-15 * (1.0 + p.norm()) || f.norm() <= 2.0 * kUlp * (1.0 + target.norm())) {
      if (f.norm() > 1e-12 * (1.0 + target.norm())) return false;  // stalled, not a root
      *x = p.x();
      *y = p.y();
      return true;
    }
    double scale = 1.0;
    int halvings = 0;
    for (; halvings < kMaxHalvings; ++halvings, scale *= 0.5) {
      const Eigen::Vector2d q = p - scale * step;
      if (!inside(q)) continue;
      const Eigen::Vector2d g = residual(q);
      // A full step is taken when it does not raise the residual beyond rounding (Newton's
      // last steps sit at the rounding floor); a shortened one must lower it.
      const double slack = scale == 1.0 ? 1e-30 + 1e-24 * target.squaredNorm() : 0.0;
      if (g.squaredNorm() <= f.squaredNorm() + slack) {
        p = q;
        f = g;
        break;
      }
    }
    if (halvings == kMaxHalvings) return false;  // no step stays in the field and helps
  }
  return false;
}

}  // namespace omnipolar
