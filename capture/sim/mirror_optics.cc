#include "capture/sim/mirror_optics.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <stdexcept>
#include <string>

namespace omnipolar::capture {

MirrorOptics::MirrorOptics(const Camera& camera, const SimTruth& truth) {
  if (camera.model() != ModelId::kHyperbolic && camera.model() != ModelId::kElliptic) {
    throw std::invalid_argument(
        "MirrorOptics: a misplaced or distorted sim camera needs a hyperbolic or elliptic "
        "camera (a perspective lens at F'), got " +
        std::string(camera.model_name()));
  }
  if (!(camera.rim_radius() < kNoRim)) {
    throw std::invalid_argument("MirrorOptics: the camera needs a rim_radius");
  }
  hyperbolic_ = camera.model() == ModelId::kHyperbolic;
  a_ = camera.mirror_params()[0];
  b_ = camera.mirror_params()[1];
  e_ = hyperbolic_ ? std::hypot(a_, b_) : std::sqrt(a_ * a_ - b_ * b_);
  rim_radius_ = camera.rim_radius();
  if (!hyperbolic_) rim_radius_ = std::min(rim_radius_, b_);
  K_ = camera.K();
  K_inv_ = K_.inverse();
  const Eigen::Vector3d tilt(truth.tilt_rad.x(), truth.tilt_rad.y(), 0.0);
  const Eigen::Matrix3d Q =
      tilt.norm() > 0.0 ? Eigen::AngleAxisd(tilt.norm(), tilt / tilt.norm()).toRotationMatrix()
                        : Eigen::Matrix3d::Identity();
  lens_from_mirror_ = camera.Rc() * Q.transpose();
  distortion_ = TrueDistortion(truth, camera);
  distorted_ = !IsZero(distortion_);
  center_ = Eigen::Vector3d(0.0, 0.0, -2.0 * e_) + truth.offset_mm;
  optical_axis_ = lens_from_mirror_.transpose() * Eigen::Vector3d::UnitZ();
  camera_radius_mm_ =
      truth.camera_radius_mm > 0.0 ? truth.camera_radius_mm : DefaultCameraRadiusMm(camera);
}

Eigen::Vector3d MirrorOptics::MirrorPointAt(double rho, double phi) const {
  const double s = hyperbolic_ ? std::sqrt(1.0 + rho * rho / (b_ * b_))
                               : std::sqrt(std::max(0.0, 1.0 - rho * rho / (b_ * b_)));
  return {rho * std::cos(phi), rho * std::sin(phi), a_ * s - e_};
}

bool MirrorOptics::PixelOf(const Eigen::Vector3d& p, Eigen::Vector2d* u) const {
  const Eigen::Vector3d c = lens_from_mirror_ * (p - center_);
  if (!(c.z() > 0.0)) return false;
  double x = c.x() / c.z(), y = c.y() / c.z();
  if (distorted_) {
    // Refuse points beyond the fold, where the distortion is no longer one-to-one.
    if (!(DistortJacobian(distortion_.data(), x, y).determinant() > 0.0)) return false;
    double xd, yd;
    Distort(distortion_.data(), x, y, &xd, &yd);
    x = xd;
    y = yd;
  }
  const Eigen::Vector3d h = K_ * Eigen::Vector3d(x, y, 1.0);
  *u = h.head<2>() / h.z();
  return true;
}

RayKind MirrorOptics::CastPixel(const Eigen::Vector2d& u, Eigen::Vector3d* origin,
                                Eigen::Vector3d* direction) const {
  const Eigen::Vector3d n = K_inv_ * Eigen::Vector3d(u.x(), u.y(), 1.0);
  double x = n.x() / n.z(), y = n.y() / n.z();
  if (distorted_ && !Undistort(distortion_.data(), x, y, &x, &y)) return RayKind::kHousing;
  const Eigen::Vector3d r =
      (lens_from_mirror_.transpose() * Eigen::Vector3d(x, y, 1.0)).normalized();

  // The quadric (z + e)^2 / a^2 -+ rho^2 / b^2 = 1 along C + s r: A s^2 + 2 B s + G = 0.
  const double sign = hyperbolic_ ? -1.0 : 1.0;
  const double wz = center_.z() + e_;
  const double ia2 = 1.0 / (a_ * a_), ib2 = sign / (b_ * b_);
  const double A = r.z() * r.z() * ia2 + (r.x() * r.x() + r.y() * r.y()) * ib2;
  const double B = wz * r.z() * ia2 + (center_.x() * r.x() + center_.y() * r.y()) * ib2;
  const double G =
      wz * wz * ia2 + (center_.x() * center_.x() + center_.y() * center_.y()) * ib2 - 1;
  const double disc = B * B - A * G;
  if (!(disc >= 0.0) || A == 0.0) return RayKind::kHousing;
  // Both roots without cancellation; the mirror is the nearest point ahead on its sheet.
  const double q = -(B + std::copysign(std::sqrt(disc), B));
  const double roots[2] = {q / A, q != 0.0 ? G / q : q / A};
  double s = std::numeric_limits<double>::infinity();
  for (double root : roots) {
    if (root > 0.0 && root < s && center_.z() + root * r.z() + e_ > 0.0) s = root;
  }
  if (!std::isfinite(s)) return RayKind::kHousing;
  const Eigen::Vector3d m = center_ + s * r;
  if (m.x() * m.x() + m.y() * m.y() > rim_radius_ * rim_radius_) return RayKind::kHousing;

  const Eigen::Vector3d normal =
      Eigen::Vector3d(m.x() * ib2, m.y() * ib2, (m.z() + e_) * ia2).normalized();
  const Eigen::Vector3d d = r - 2.0 * r.dot(normal) * normal;
  // The camera's body: the disc about C across the optical axis, where the reflected ray
  // crosses that plane ahead of the mirror.
  const double along = d.dot(optical_axis_);
  if (along != 0.0) {
    const double t = (center_ - m).dot(optical_axis_) / along;
    if (t > 0.0 && (m + t * d - center_).squaredNorm() < camera_radius_mm_ * camera_radius_mm_) {
      return RayKind::kReflection;
    }
  }
  *origin = m;
  *direction = d.normalized();
  return RayKind::kScene;
}

}  // namespace omnipolar::capture
