#include "calib/alignment_model.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <stdexcept>

namespace omnipolar {

namespace {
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
}  // namespace

MisplacedCamera::MisplacedCamera(const Camera& nominal, const Misplacement& misplacement)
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
  Eigen::Vector3d n;
  rim_z_ = MirrorAt(nominal.rim_radius(), 0.0, &n).z();
  center_ = Eigen::Vector3d(0.0, 0.0, -2.0 * e_) + misplacement.offset_mm;
  const Eigen::Vector3d tilt(misplacement.tilt_rad.x(), misplacement.tilt_rad.y(), 0.0);
  const Eigen::Matrix3d R =
      tilt.norm() > 0.0 ? Eigen::AngleAxisd(tilt.norm(), tilt.normalized()).toRotationMatrix()
                        : Eigen::Matrix3d::Identity();
  KR_ = nominal.K() * R * nominal.Rc();
  R_lens_ = R * nominal.Rc();
}

Eigen::Vector3d MisplacedCamera::MirrorAt(double x, double y, Eigen::Vector3d* normal) const {
  return MirrorAtImpl(a_, b_, e_, hyperbolic_, x, y, normal);
}

Eigen::Vector3d MisplacedCamera::Reflected(double x, double y) const {
  Eigen::Vector3d n;
  const Eigen::Vector3d m = MirrorAt(x, y, &n);
  const Eigen::Vector3d i = (m - center_).normalized();
  return i - 2.0 * i.dot(n) * n;
}

bool MisplacedCamera::PixelFromMirror(const Eigen::Vector3d& m, Eigen::Vector2d* u) const {
  // The lens's own distortion, if it has one, acts in its frame (camera.h).
  if (nominal_.has_distortion()) return nominal_.PixelFromLensRay(R_lens_ * (m - center_), u);
  const Eigen::Vector3d h = KR_ * (m - center_);
  if (!(h.z() > 0.0)) return false;
  *u = h.head<2>() / h.z();
  return true;
}

bool MisplacedCamera::ProjectDirection(const Eigen::Vector3d& d, Eigen::Vector2d* u) const {
  Eigen::Vector3d m0;
  if (!nominal_.MirrorPoint(1e6 * d, &m0)) return false;
  // Two residuals: the reflected ray's components across d, in a basis orthogonal to d.
  const Eigen::Vector3d dn = d.normalized();
  const Eigen::Vector3d e1 = dn.unitOrthogonal(), e2 = dn.cross(e1);
  auto residual = [&](const Eigen::Vector2d& p) {
    const Eigen::Vector3d r = Reflected(p.x(), p.y());
    return Eigen::Vector2d(r.dot(e1), r.dot(e2));
  };
  Eigen::Vector2d p = m0.head<2>();
  const double h = 1e-6 * (1.0 + nominal_.rim_radius());
  bool converged = false;
  for (int it = 0; it < 20; ++it) {
    const Eigen::Vector2d f = residual(p);
    Eigen::Matrix2d J;
    J.col(0) = (residual(p + Eigen::Vector2d(h, 0)) - f) / h;
    J.col(1) = (residual(p + Eigen::Vector2d(0, h)) - f) / h;
    const Eigen::Vector2d step = -J.partialPivLu().solve(f);
    if (!step.allFinite()) return false;
    p += step;
    if (step.norm() < 1e-12 * (1.0 + nominal_.rim_radius())) {
      converged = true;
      break;
    }
  }
  if (!converged || p.squaredNorm() > nominal_.rim_radius() * nominal_.rim_radius()) {
    return false;
  }
  // The root must reflect towards +d, not -d.
  if (Reflected(p.x(), p.y()).dot(dn) <= 0.0) return false;
  Eigen::Vector3d n;
  return PixelFromMirror(MirrorAt(p.x(), p.y(), &n), u);
}

RowMatrixX2d MisplacedCamera::RimPixels(int samples) const {
  RowMatrixX2d out(samples, 2);
  const double r = nominal_.rim_radius();
  for (int k = 0; k < samples; ++k) {
    const double phi = 2.0 * M_PI * k / samples;
    Eigen::Vector2d u;
    if (PixelFromMirror({r * std::cos(phi), r * std::sin(phi), rim_z_}, &u)) {
      out.row(k) = u.transpose();
    } else {
      out.row(k).setConstant(std::numeric_limits<double>::quiet_NaN());
    }
  }
  return out;
}

}  // namespace omnipolar
