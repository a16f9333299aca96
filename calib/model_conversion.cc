#include "calib/model_conversion.h"

#include <cmath>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar {
namespace {

// The coefficients on x' of a distortion d on x = sigma x'.
RadTan DistortionInScaledCoordinates(const RadTan& d, double sigma) {
  return {d[0] * sigma * sigma, d[1] * sigma * sigma * sigma * sigma, d[2] * sigma, d[3] * sigma};
}

}  // namespace

Eigen::Matrix3d ReflectionToUnified(ModelId model) {
  if (model == ModelId::kElliptic) return -Eigen::Matrix3d::Identity();
  return Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal();
}

UnifiedShape UnifiedShapeOf(ModelId model, const double* p) {
  switch (model) {
    case ModelId::kHyperbolic: {
      const double a = p[0], b = p[1], e = std::hypot(a, b);
      const double den = 2.0 * a * a + b * b;
      return {2.0 * e * a / den, b * b / den};
    }
    case ModelId::kElliptic: {
      const double a = p[0], b = p[1], e = std::sqrt((a - b) * (a + b));
      const double den = 2.0 * a * a - b * b;
      return {2.0 * e * a / den, b * b / den};
    }
    case ModelId::kParabolic:
      return {1.0, p[0]};
    case ModelId::kUnified:
      break;
  }
  ThrowInvalid("UnifiedShapeOf needs a mirror model, got the unified model");
}

UnifiedEquivalent UnifiedFromMirror(const Camera& mirror) {
  if (mirror.model() == ModelId::kUnified) {
    ThrowInvalid("UnifiedFromMirror needs a mirror camera, got a UnifiedCamera");
  }
  const Eigen::Matrix3d& Rc = mirror.Rc();
  const double tilt = std::max(Rc.row(2).head<2>().cwiseAbs().maxCoeff(),
                               Rc.col(2).head<2>().cwiseAbs().maxCoeff());
  if (tilt > 1e-12) {
    ThrowInvalid(
        "UnifiedFromMirror needs an aligned camera (Rc a rotation about the mirror "
        "axis z); a tilted lens has no exact unified equivalent, got Rc = " +
        FormatMatrix(Rc));
  }
  const UnifiedShape shape = UnifiedShapeOf(mirror.model(), mirror.mirror_params().data());
  const Eigen::Matrix3d K = mirror.K() * Eigen::Vector3d(shape.s, shape.s, 1.0).asDiagonal();
  // The lens's normalised coordinates are sigma times the unified ones.
  const double sigma = shape.s / mirror.lens_scale();
  return {UnifiedCamera(shape.xi, K, DistortionInScaledCoordinates(mirror.distortion(), sigma)),
          ReflectionToUnified(mirror.model()) * Rc};
}

MirrorEquivalent MirrorFromUnified(const UnifiedCamera& unified, ModelId model, double scale_mm) {
  CheckPositive(scale_mm, "scale_mm (the mirror's a, or b for the parabolic mirror)");
  const double xi = unified.mirror_params()[0];
  const auto K_mirror = [&](double s) -> Eigen::Matrix3d {
    return unified.K() * Eigen::Vector3d(1.0 / s, 1.0 / s, 1.0).asDiagonal();
  };
  const Eigen::Matrix3d D = ReflectionToUnified(model);  // its own inverse
  // The mirror lens's normalised coordinates are sigma times the unified ones (1 parabolic).
  const auto lens = [&](double sigma) {
    return DistortionInScaledCoordinates(unified.distortion(), 1.0 / sigma);
  };
  if (model == ModelId::kParabolic) {
    if (!(std::abs(xi - 1.0) <= 1e-12)) {
      std::ostringstream out;
      out << "a parabolic mirror is xi = 1 exactly, got xi = " << xi;
      ThrowInvalid(out.str());
    }
    return {ParabolicCamera(scale_mm, K_mirror(scale_mm), Eigen::Matrix3d::Identity(), kNoRim,
                            lens(1.0)),
            D};
  }
  if (model != ModelId::kHyperbolic && model != ModelId::kElliptic) {
    ThrowInvalid("MirrorFromUnified needs a mirror model, got the unified model");
  }
  if (!(xi > 0.0 && xi < 1.0)) {
    std::ostringstream out;
    out << "a " << (model == ModelId::kHyperbolic ? "hyperbolic" : "elliptic")
        << " mirror needs 0 < xi < 1, got xi = " << xi;
    ThrowInvalid(out.str());
  }
  // q = sqrt(1 - xi^2) written without cancellation near xi = 1.
  const double q = std::sqrt((1.0 - xi) * (1.0 + xi));
  const double a = scale_mm;
  // Hyperbolic 2q / (1 - q) = 2q (1 + q) / xi^2, without the cancellation of 1 - q near xi = 0.
  const double t =
      model == ModelId::kHyperbolic ? 2.0 * q * (1.0 + q) / (xi * xi) : 2.0 * q / (1.0 + q);
  const double b = a * std::sqrt(t);
  const double s = model == ModelId::kHyperbolic ? t / (2.0 + t) : t / (2.0 - t);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  if (model == ModelId::kHyperbolic) {
    return {HyperbolicCamera(a, b, K_mirror(s), I, kNoRim, lens(s)), D};
  }
  return {EllipticCamera(a, b, K_mirror(s), I, kNoRim, lens(s)), D};
}

}  // namespace omnipolar
