#include "calib/alignment_model.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace omnipolar {

namespace {

constexpr double kDefaultReflectionHalfAngleRad = 12.0 * M_PI / 180.0;
constexpr int kNewtonIterations = 20;

Eigen::Vector3d MirrorAtImpl(double a, double b, double e, bool hyperbolic, double x, double y,
                             Eigen::Vector3d* normal) {
  const double rho2 = x * x + y * y;
  const double s =
      hyperbolic ? std::sqrt(1.0 + rho2 / (b * b)) : std::sqrt(std::max(0.0, 1.0 - rho2 / (b * b)));
  const double z = a * s - e;
  // Gradient of (z + e)^2 / a^2 -+ rho^2 / b^2.
  const double sign = hyperbolic ? -1.0 : 1.0;
  *normal = Eigen::Vector3d(sign * x / (b * b), sign * y / (b * b), (z + e) / (a * a)).normalized();
  return {x, y, z};
}

Eigen::Matrix3d TiltRotation(const Eigen::Vector2d& tilt_rad) {
  const Eigen::Vector3d tilt(tilt_rad.x(), tilt_rad.y(), 0.0);
  const double angle = tilt.norm();
  return angle > 0.0 ? Eigen::AngleAxisd(angle, tilt / angle).toRotationMatrix()
                     : Eigen::Matrix3d::Identity();
}

}  // namespace

MisplacedCamera::MisplacedCamera(const Camera& nominal, const Misplacement& misplacement,
                                 const RadTan& distortion, double camera_radius_mm)
    : nominal_(nominal) {
  if (nominal.model() != ModelId::kHyperbolic && nominal.model() != ModelId::kElliptic) {
    throw std::invalid_argument(
        "MisplacedCamera: needs a hyperbolic or elliptic camera (a perspective camera at F'), "
        "got " +
        std::string(nominal.model_name()));
  }
  if (nominal.rim_radius() == kNoRim) {
    throw std::invalid_argument("MisplacedCamera: the camera needs a rim_radius");
  }
  hyperbolic_ = nominal.model() == ModelId::kHyperbolic;
  a_ = nominal.mirror_params()[0];
  b_ = nominal.mirror_params()[1];
  e_ = hyperbolic_ ? std::hypot(a_, b_) : std::sqrt(a_ * a_ - b_ * b_);
  rim_radius_ = hyperbolic_ ? nominal.rim_radius() : std::min(nominal.rim_radius(), b_);
  Eigen::Vector3d n;
  rim_z_ = MirrorAt(rim_radius_, 0.0, &n).z();
  center_ = Eigen::Vector3d(0.0, 0.0, -2.0 * e_) + misplacement.offset_mm;
  lens_from_mirror_ = nominal.Rc() * TiltRotation(misplacement.tilt_rad).transpose();
  optical_axis_ = lens_from_mirror_.transpose() * Eigen::Vector3d::UnitZ();
  distortion_ = IsZero(distortion) ? nominal.distortion() : distortion;
  distorted_ = !IsZero(distortion_);
  camera_radius_mm_ = camera_radius_mm > 0.0 ? camera_radius_mm
                                             : 2.0 * e_ * std::tan(kDefaultReflectionHalfAngleRad);
}

Eigen::Vector3d MisplacedCamera::MirrorAt(double x, double y, Eigen::Vector3d* normal) const {
  return MirrorAtImpl(a_, b_, e_, hyperbolic_, x, y, normal);
}

Eigen::Vector3d MisplacedCamera::Reflected(double x, double y, Eigen::Vector3d* m) const {
  Eigen::Vector3d n;
  *m = MirrorAt(x, y, &n);
  const Eigen::Vector3d i = (*m - center_).normalized();
  return i - 2.0 * i.dot(n) * n;
}

bool MisplacedCamera::PixelFromMirror(const Eigen::Vector3d& m, Eigen::Vector2d* u) const {
  const Eigen::Vector3d c = lens_from_mirror_ * (m - center_);
  if (!(c.z() > 0.0)) return false;
  double x = c.x() / c.z(), y = c.y() / c.z();
  if (distorted_) {
    if (!(DistortJacobian(distortion_.data(), x, y).determinant() > 0.0)) return false;
    double xd, yd;
    Distort(distortion_.data(), x, y, &xd, &yd);
    x = xd;
    y = yd;
  }
  const Eigen::Vector3d h = nominal_.K() * Eigen::Vector3d(x, y, 1.0);
  *u = h.head<2>() / h.z();
  return true;
}

bool MisplacedCamera::Solve(const Eigen::Vector3d& target, bool finite, Eigen::Vector2d* u,
                            Eigen::Vector2d* mirror_xy) const {
  Eigen::Vector3d m0;
  if (mirror_xy && mirror_xy->allFinite()) {
    Eigen::Vector3d n;
    m0 = MirrorAt(mirror_xy->x(), mirror_xy->y(), &n);
  } else {
    // The central mirror point, on the whole sheet: a misplaced camera sees a little beyond
    // where the central one's rim cuts it off.
    const Eigen::Vector3d X = finite ? target : Eigen::Vector3d(1e6 * target);
    const double params[2] = {a_, b_};
    const bool found = hyperbolic_ ? HyperbolicModel::MirrorFromScene(params, X.data(), m0.data())
                                   : EllipticModel::MirrorFromScene(params, X.data(), m0.data());
    if (!found) return false;
  }
  // Two residuals: the reflected ray's components across the wanted direction, in a basis
  // fixed at the start (the wanted direction of a finite point moves a little with m, and a
  // fixed basis keeps the residual smooth; both vanish together at the solution).
  const Eigen::Vector3d d0 = finite ? Eigen::Vector3d((target - m0).normalized()) : target;
  const Eigen::Vector3d e1 = d0.unitOrthogonal(), e2 = d0.cross(e1);
  auto residual = [&](const Eigen::Vector2d& p) {
    Eigen::Vector3d m;
    const Eigen::Vector3d r = Reflected(p.x(), p.y(), &m);
    const Eigen::Vector3d wanted = finite ? Eigen::Vector3d((target - m).normalized()) : target;
    return Eigen::Vector2d((r - wanted).dot(e1), (r - wanted).dot(e2));
  };
  Eigen::Vector2d p = m0.head<2>();
  const double h = 1e-6 * (1.0 + rim_radius_);
  bool converged = false;
  for (int it = 0; it < kNewtonIterations; ++it) {
    const Eigen::Vector2d f = residual(p);
    Eigen::Matrix2d J;
    J.col(0) = (residual(p + Eigen::Vector2d(h, 0)) - f) / h;
    J.col(1) = (residual(p + Eigen::Vector2d(0, h)) - f) / h;
    const Eigen::Vector2d step = -J.partialPivLu().solve(f);
    if (!step.allFinite()) return false;
    p += step;
    if (step.norm() < 1e-12 * (1.0 + rim_radius_)) {
      converged = true;
      break;
    }
  }
  if (!converged || p.squaredNorm() > rim_radius_ * rim_radius_) return false;
  if (mirror_xy) *mirror_xy = p;
  // The root must reflect towards the target, not away from it.
  Eigen::Vector3d m;
  const Eigen::Vector3d r = Reflected(p.x(), p.y(), &m);
  if (r.dot(finite ? Eigen::Vector3d(target - m) : target) <= 0.0) return false;
  return PixelFromMirror(m, u);
}

bool MisplacedCamera::ProjectDirection(const Eigen::Vector3d& d, Eigen::Vector2d* u) const {
  return Solve(d.normalized(), false, u);
}

bool MisplacedCamera::ProjectPoint(const Eigen::Vector3d& X, Eigen::Vector2d* u,
                                   Eigen::Vector2d* mirror_xy) const {
  return Solve(X, true, u, mirror_xy);
}

RowMatrixX2d MisplacedCamera::RimPixels(int samples) const {
  RowMatrixX2d out(samples, 2);
  for (int k = 0; k < samples; ++k) {
    const double phi = 2.0 * M_PI * k / samples;
    Eigen::Vector2d u;
    if (PixelFromMirror({rim_radius_ * std::cos(phi), rim_radius_ * std::sin(phi), rim_z_}, &u)) {
      out.row(k) = u.transpose();
    } else {
      out.row(k).setConstant(std::numeric_limits<double>::quiet_NaN());
    }
  }
  return out;
}

RowMatrixX2d MisplacedCamera::DiscPixels(int samples, RowMatrixX2d* mirror_xy) const {
  // A basis of the body's plane that turns smoothly with the axis (Gram-Schmidt from x).
  const Eigen::Vector3d e1 =
      (Eigen::Vector3d::UnitX() - optical_axis_.x() * optical_axis_).normalized();
  const Eigen::Vector3d e2 = optical_axis_.cross(e1);
  RowMatrixX2d out(samples, 2);
  if (mirror_xy && mirror_xy->rows() != samples) {
    mirror_xy->setConstant(samples, 2, std::numeric_limits<double>::quiet_NaN());
  }
  for (int k = 0; k < samples; ++k) {
    const double phi = 2.0 * M_PI * k / samples;
    const Eigen::Vector3d edge =
        center_ + camera_radius_mm_ * (std::cos(phi) * e1 + std::sin(phi) * e2);
    Eigen::Vector2d u, start;
    if (mirror_xy) start = mirror_xy->row(k).transpose();
    if (ProjectPoint(edge, &u, mirror_xy ? &start : nullptr)) {
      if (mirror_xy) mirror_xy->row(k) = start.transpose();
      out.row(k) = u.transpose();
    } else {
      out.row(k).setConstant(std::numeric_limits<double>::quiet_NaN());
    }
  }
  return out;
}

}  // namespace omnipolar
