#include "geometry/camera.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar {
namespace {

constexpr double kRotationTolerance = 1e-9;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void CheckIntrinsics(const Eigen::Matrix3d& K) {
  CheckFinite(K, "K");
  // u ~ K r is only a pinhole / affine camera when K's last row is (0, 0, 1).
  if (std::abs(K(2, 0)) > 1e-12 || std::abs(K(2, 1)) > 1e-12 || std::abs(K(2, 2) - 1.0) > 1e-12) {
    ThrowInvalid("K must have the last row (0, 0, 1), got " + FormatMatrix(K));
  }
  if (!(std::abs(K.determinant()) > 0.0)) {
    ThrowInvalid("K must be invertible, got " + FormatMatrix(K));
  }
}

}  // namespace

void CheckRotation(const Eigen::Matrix3d& R, const char* what) {
  CheckFinite(R, what);
  const double off = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (off > kRotationTolerance || !(det > 0.0)) {
    std::ostringstream out;
    out << what << " must be a rotation (R^T R = I to " << kRotationTolerance << ", det = +1), got "
        << FormatMatrix(R) << " with |R^T R - I| = " << off << " and det = " << det;
    ThrowInvalid(out.str());
  }
}

Camera::Camera(ModelId model, std::vector<double> params, const Eigen::Matrix3d& K,
               const Eigen::Matrix3d& Rc, double rim_radius, const RadTan& distortion)
    : model_(model),
      params_(std::move(params)),
      K_(K),
      Rc_(Rc),
      rim_radius_(rim_radius),
      distortion_(distortion) {
  CheckIntrinsics(K);
  CheckRotation(Rc, "Rc");
  if (!(rim_radius > 0.0)) {
    std::ostringstream out;
    out << "rim_radius must be > 0 mm (or None for no rim), got " << rim_radius;
    ThrowInvalid(out.str());
  }
  for (const double k : distortion) {
    if (!std::isfinite(k)) {
      std::ostringstream out;
      out << "distortion must be 4 finite numbers (k1, k2, p1, p2), got (" << distortion[0] << ", "
          << distortion[1] << ", " << distortion[2] << ", " << distortion[3] << ")";
      ThrowInvalid(out.str());
    }
  }
  distorted_ = !IsZero(distortion_);
  KRc_ = K_ * Rc_;
  K_inv_ = K_.inverse();
  H_ = Rc_.transpose() * K_inv_;
  lens_scale_ = VisitModel(model_, [&](auto m) { return decltype(m)::LensScale(params_.data()); });
  fold_radius2_ = RadialFoldRadius2(distortion_);
}

std::string_view Camera::model_name() const {
  return VisitModel(model_, [](auto model) { return decltype(model)::kName; });
}

bool Camera::InsideRim(const Eigen::Vector3d& m) const {
  return rim_radius_ == kNoRim || m.head<2>().squaredNorm() <= rim_radius_ * rim_radius_;
}

bool Camera::DistortLens(const Eigen::Vector2d& w, Eigen::Vector2d* w_d) const {
  const double x = w.x() / lens_scale_, y = w.y() / lens_scale_;
  // Beyond the fold another, nearer point has the same image: such a point is not imaged.
  if (!(x * x + y * y < fold_radius2_)) return false;
  if (!(DistortJacobian(distortion_.data(), x, y).determinant() > 0.0)) return false;
  DistortScaled(distortion_.data(), lens_scale_, w.x(), w.y(), &w_d->x(), &w_d->y());
  return w_d->allFinite();
}

bool Camera::UndistortLens(const Eigen::Vector2d& w_d, Eigen::Vector2d* w) const {
  double x, y;
  if (!Undistort(distortion_.data(), w_d.x() / lens_scale_, w_d.y() / lens_scale_, &x, &y)) {
    return false;
  }
  if (!(x * x + y * y < fold_radius2_)) return false;  // a root beyond the fold: not the ray
  *w = lens_scale_ * Eigen::Vector2d(x, y);
  return true;
}

bool Camera::PixelFromLensRay(const Eigen::Vector3d& c, Eigen::Vector2d* u) const {
  // The ray must leave the camera forwards: depth > 0 in the camera's own frame.
  if (!(c.z() > 0.0)) return false;
  if (!distorted_) {
    const Eigen::Vector3d uh = K_ * c;
    *u = uh.head<2>() / uh.z();
    return u->allFinite();
  }
  Eigen::Vector2d w_d;
  if (!DistortLens(c.head<2>() / c.z(), &w_d)) return false;
  const Eigen::Vector3d uh = K_ * w_d.homogeneous();
  *u = uh.head<2>() / uh.z();
  return u->allFinite();
}

bool Camera::PixelFromMirror(const Eigen::Vector3d& m, Eigen::Vector2d* u) const {
  Eigen::Vector3d r;  // the camera ray in F
  VisitModel(model_, [&](auto model) {
    decltype(model)::RayFromMirror(params_.data(), m.data(), r.data());
  });
  if (distorted_) return PixelFromLensRay(Rc_ * r, u);
  // Without distortion: the original arithmetic, bit for bit.
  const Eigen::Vector3d uh = KRc_ * r;
  // The ray must leave the camera forwards: depth > 0 in the camera's own frame.
  if (!((Rc_.row(2) * r)(0) > 0.0)) return false;
  *u = uh.head<2>() / uh.z();
  return u->allFinite();
}

bool Camera::UndistortPixel(const Eigen::Vector2d& u, Eigen::Vector2d* undistorted) const {
  if (!u.allFinite()) return false;
  if (!distorted_) {
    *undistorted = u;
    return true;
  }
  const Eigen::Vector3d n = K_inv_ * u.homogeneous();
  Eigen::Vector2d w;
  if (!UndistortLens(n.head<2>() / n.z(), &w)) return false;
  const Eigen::Vector3d uh = K_ * w.homogeneous();
  *undistorted = uh.head<2>() / uh.z();
  return true;
}

bool Camera::DistortPixel(const Eigen::Vector2d& undistorted, Eigen::Vector2d* u) const {
  if (!undistorted.allFinite()) return false;
  if (!distorted_) {
    *u = undistorted;
    return true;
  }
  const Eigen::Vector3d n = K_inv_ * undistorted.homogeneous();
  Eigen::Vector2d w_d;
  if (!DistortLens(n.head<2>() / n.z(), &w_d)) return false;
  const Eigen::Vector3d uh = K_ * w_d.homogeneous();
  *u = uh.head<2>() / uh.z();
  return true;
}

bool Camera::Image(const Eigen::Vector3d& X, Eigen::Vector3d* m, Eigen::Vector2d* u) const {
  const bool hit = VisitModel(model_, [&](auto model) {
    return decltype(model)::MirrorFromScene(params_.data(), X.data(), m->data());
  });
  return hit && InsideRim(*m) && PixelFromMirror(*m, u);
}

bool Camera::MirrorPoint(const Eigen::Vector3d& X, Eigen::Vector3d* m) const {
  Eigen::Vector3d mirror;
  Eigen::Vector2d u;
  if (!Image(X, &mirror, &u)) return false;
  *m = mirror;
  return true;
}

bool Camera::Project(const Eigen::Vector3d& X, Eigen::Vector2d* u) const {
  Eigen::Vector3d m;
  Eigen::Vector2d pixel;
  if (!Image(X, &m, &pixel)) return false;
  *u = pixel;
  return true;
}

bool Camera::Backproject(const Eigen::Vector2d& u, Eigen::Vector3d* m) const {
  Eigen::Vector3d v;
  if (!distorted_) {
    v = H_ * u.homogeneous();
  } else if (!RayFromPixel<double>(u, &v)) {
    return false;
  }
  Eigen::Vector3d mirror;
  const bool hit = VisitModel(model_, [&](auto model) {
    return decltype(model)::MirrorFromRay(params_.data(), v.data(), mirror.data());
  });
  if (!hit || !InsideRim(mirror)) return false;
  *m = mirror;
  return true;
}

Eigen::Vector3d Camera::BearingFromMirror(const Eigen::Vector3d& m) const {
  const double sign = VisitModel(model_, [](auto model) { return decltype(model)::kBearingSign; });
  return sign * m.normalized();
}

bool Camera::Bearing(const Eigen::Vector2d& u, Eigen::Vector3d* d) const {
  Eigen::Vector3d m;
  if (!Backproject(u, &m)) return false;
  *d = BearingFromMirror(m);
  return true;
}

namespace {

template <int kOut, typename In, typename F>
Eigen::Matrix<double, Eigen::Dynamic, kOut, Eigen::RowMajor> MapRows(const In& in, F&& f) {
  Eigen::Matrix<double, Eigen::Dynamic, kOut, Eigen::RowMajor> out(in.rows(), kOut);
  for (Eigen::Index i = 0; i < in.rows(); ++i) {
    Eigen::Matrix<double, kOut, 1> value;
    const auto row = in.row(i).transpose().eval();
    if (row.allFinite() && f(row, &value)) {
      out.row(i) = value.transpose();
    } else {
      out.row(i).setConstant(kNaN);
    }
  }
  return out;
}

}  // namespace

RowMatrixX2d Camera::Project(const Eigen::Ref<const RowMatrixX3d>& X) const {
  return MapRows<2>(X,
                    [this](const Eigen::Vector3d& x, Eigen::Vector2d* u) { return Project(x, u); });
}

RowMatrixX3d Camera::MirrorPoint(const Eigen::Ref<const RowMatrixX3d>& X) const {
  return MapRows<3>(
      X, [this](const Eigen::Vector3d& x, Eigen::Vector3d* m) { return MirrorPoint(x, m); });
}

RowMatrixX3d Camera::Backproject(const Eigen::Ref<const RowMatrixX2d>& u) const {
  return MapRows<3>(
      u, [this](const Eigen::Vector2d& p, Eigen::Vector3d* m) { return Backproject(p, m); });
}

RowMatrixX3d Camera::Bearing(const Eigen::Ref<const RowMatrixX2d>& u) const {
  return MapRows<3>(u,
                    [this](const Eigen::Vector2d& p, Eigen::Vector3d* d) { return Bearing(p, d); });
}

RowMatrixX2d Camera::UndistortPixel(const Eigen::Ref<const RowMatrixX2d>& u) const {
  return MapRows<2>(
      u, [this](const Eigen::Vector2d& p, Eigen::Vector2d* q) { return UndistortPixel(p, q); });
}

RowMatrixX2d Camera::DistortPixel(const Eigen::Ref<const RowMatrixX2d>& undistorted) const {
  return MapRows<2>(undistorted, [this](const Eigen::Vector2d& p, Eigen::Vector2d* q) {
    return DistortPixel(p, q);
  });
}

RowMatrixX2d Camera::RimPixels(int samples) const {
  double radius = rim_radius_;
  if (model_ == ModelId::kElliptic) radius = std::min(radius, params_[1]);
  if (radius == kNoRim || model_ == ModelId::kUnified || samples < 1) return RowMatrixX2d(0, 2);
  // Height of the mirror at that radius, from each quadric.
  double z = 0.0;
  const double r2 = radius * radius;
  switch (model_) {
    case ModelId::kHyperbolic:
      z = params_[0] * std::sqrt(1.0 + r2 / (params_[1] * params_[1])) -
          std::hypot(params_[0], params_[1]);
      break;
    case ModelId::kElliptic:
      z = params_[0] * std::sqrt(std::max(0.0, 1.0 - r2 / (params_[1] * params_[1]))) -
          std::sqrt(params_[0] * params_[0] - params_[1] * params_[1]);
      break;
    default:
      z = r2 / (2.0 * params_[0]) - params_[0] / 2.0;
  }
  RowMatrixX2d out(samples, 2);
  for (int k = 0; k < samples; ++k) {
    const double phi = 2.0 * M_PI * k / samples;
    Eigen::Vector2d u;
    if (PixelFromMirror(Eigen::Vector3d(radius * std::cos(phi), radius * std::sin(phi), z), &u)) {
      out.row(k) = u.transpose();
    } else {
      out.row(k).setConstant(kNaN);
    }
  }
  return out;
}

Eigen::Matrix3d Camera::PlaneConic(const Eigen::Vector3d& n) const {
  const Eigen::Matrix3d A_ray = VisitModel(model_, [&](auto model) -> Eigen::Matrix3d {
    using Model = decltype(model);
    if constexpr (Model::kPerspective) {
      return PerspectivePlaneConic<Model>(params_.data(), n);
    } else {
      return Model::PlaneConic(params_.data(), n);
    }
  });
  return H_.transpose() * A_ray * H_;
}

HyperbolicCamera::HyperbolicCamera(double a, double b, const Eigen::Matrix3d& K,
                                   const Eigen::Matrix3d& Rc, double rim_radius,
                                   const RadTan& distortion)
    : Camera(ModelId::kHyperbolic, {a, b}, K, Rc, rim_radius, distortion) {
  CheckPositive(a, "HyperbolicCamera a (mm)");
  CheckPositive(b, "HyperbolicCamera b (mm)");
}

EllipticCamera::EllipticCamera(double a, double b, const Eigen::Matrix3d& K,
                               const Eigen::Matrix3d& Rc, double rim_radius,
                               const RadTan& distortion)
    : Camera(ModelId::kElliptic, {a, b}, K, Rc, rim_radius, distortion) {
  CheckPositive(a, "EllipticCamera a (mm)");
  CheckPositive(b, "EllipticCamera b (mm)");
  if (!(b < a)) {
    std::ostringstream out;
    out << "EllipticCamera needs b < a (the foci lie on the major axis), got a = " << a
        << " mm, b = " << b << " mm";
    ThrowInvalid(out.str());
  }
}

ParabolicCamera::ParabolicCamera(double b, const Eigen::Matrix3d& K, const Eigen::Matrix3d& Rc,
                                 double rim_radius, const RadTan& distortion)
    : Camera(ModelId::kParabolic, {b}, K, Rc, rim_radius, distortion) {
  CheckPositive(b, "ParabolicCamera b (mm)");
  const double tilt = std::max(Rc.row(2).head<2>().cwiseAbs().maxCoeff(),
                               Rc.col(2).head<2>().cwiseAbs().maxCoeff());
  if (tilt > 1e-9) {
    ThrowInvalid(
        "ParabolicCamera Rc must be a rotation about the mirror axis z (an orthographic "
        "camera along the axis), got " +
        FormatMatrix(Rc));
  }
}

UnifiedCamera::UnifiedCamera(double xi, const Eigen::Matrix3d& K, const RadTan& distortion)
    : Camera(ModelId::kUnified, {xi}, K, Eigen::Matrix3d::Identity(), kNoRim, distortion) {
  if (!(xi >= 0.0) || !std::isfinite(xi)) {
    std::ostringstream out;
    out << "UnifiedCamera xi must be a finite number >= 0, got " << xi;
    ThrowInvalid(out.str());
  }
}

Camera MakeCamera(ModelId model, const std::vector<double>& params, const Eigen::Matrix3d& K,
                  const Eigen::Matrix3d& Rc, double rim_radius, const RadTan& distortion) {
  const int expected = VisitModel(model, [](auto m) { return decltype(m)::kNumParams; });
  if (static_cast<int>(params.size()) != expected) {
    std::ostringstream out;
    out << "a " << ModelName(model) << " camera takes " << expected << " mirror parameter"
        << (expected == 1 ? "" : "s") << ", got " << params.size();
    ThrowInvalid(out.str());
  }
  switch (model) {
    case ModelId::kHyperbolic:
      return HyperbolicCamera(params[0], params[1], K, Rc, rim_radius, distortion);
    case ModelId::kElliptic:
      return EllipticCamera(params[0], params[1], K, Rc, rim_radius, distortion);
    case ModelId::kParabolic:
      return ParabolicCamera(params[0], K, Rc, rim_radius, distortion);
    case ModelId::kUnified:
      break;
  }
  if (!Rc.isIdentity(0.0) || rim_radius != kNoRim) {
    ThrowInvalid("a unified camera has no Rc and no rim (Rc = I, no rim_radius)");
  }
  return UnifiedCamera(params[0], K, distortion);
}

}  // namespace omnipolar
