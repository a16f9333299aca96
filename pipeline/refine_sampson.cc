#include "pipeline/refine_sampson.h"

#include <ceres/jet.h>

#include <limits>
#include <string>
#include <vector>

#include "geometry/check.h"
#include "geometry/mirror_models.h"

namespace omnipolar {

std::optional<BearingObservation> ObserveBearing(const Camera& cam, const Eigen::Vector2d& u) {
  BearingObservation o;
  // Camera::Bearing owns the validity checks (sheet, rim); the Jets only differentiate it.
  if (!cam.Bearing(u, &o.bearing)) return std::nullopt;
  using Jet = ceres::Jet<double, 2>;
  const Eigen::Matrix<Jet, 2, 1> pixel(Jet(u.x(), 0), Jet(u.y(), 1));
  Eigen::Matrix<Jet, 3, 1> ray;  // through the lens distortion, if any
  if (!cam.RayFromPixel(pixel, &ray)) return std::nullopt;
  std::vector<Jet> params(cam.mirror_params().begin(), cam.mirror_params().end());
  Eigen::Matrix<Jet, 3, 1> m;
  const auto [hit, sign] = VisitModel(cam.model(), [&](auto model) {
    using Model = decltype(model);
    return std::pair{Model::MirrorFromRay(params.data(), ray.data(), m.data()),
                     Model::kBearingSign};
  });
  if (!hit) return std::nullopt;
  const Eigen::Matrix<Jet, 3, 1> d = m / m.norm();
  for (int i = 0; i < 3; ++i) o.jacobian.row(i) = sign * d(i).v.transpose();
  return o;
}

Eigen::VectorXd SampsonErrorsPx(const Motion& motion, const Eigen::Ref<const RowMatrixX2d>& u1,
                                const Eigen::Ref<const RowMatrixX2d>& u2, const Camera& cam1,
                                const Camera& cam2) {
  if (u1.rows() != u2.rows()) {
    ThrowInvalid("u1 and u2 must have the same number of rows, got " + std::to_string(u1.rows()) +
                 " and " + std::to_string(u2.rows()));
  }
  CheckFinite(motion.R, "R");
  CheckRotation(motion.R, "R");
  CheckFinite(motion.t, "t");
  if (motion.t.norm() == 0.0) ThrowInvalid("t must be non-zero (no epipolar geometry at t = 0)");
  const Eigen::Vector3d t = motion.t.normalized();
  Eigen::VectorXd errors(u1.rows());
  for (Eigen::Index i = 0; i < u1.rows(); ++i) {
    errors(i) = std::numeric_limits<double>::quiet_NaN();
    if (!u1.row(i).allFinite() || !u2.row(i).allFinite()) continue;
    const auto o1 = ObserveBearing(cam1, u1.row(i).transpose());
    const auto o2 = ObserveBearing(cam2, u2.row(i).transpose());
    if (o1 && o2) errors(i) = SampsonErrorPx<double>(motion.R, t, *o1, *o2);
  }
  return errors;
}

}  // namespace omnipolar
