#include "calib/calibrate_init.h"

#include <ceres/rotation.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "calib/calibrate_residual.h"

namespace omnipolar {

IntrinsicParams IntrinsicsOf(const Camera& camera) {
  IntrinsicParams p{};
  const Eigen::Matrix3d& K = camera.K();
  p[kFx] = K(0, 0);
  p[kFy] = K(1, 1);
  p[kSkew] = K(0, 1);
  p[kCx] = K(0, 2);
  p[kCy] = K(1, 2);
  const auto& mirror = camera.mirror_params();
  for (size_t i = 0; i < mirror.size(); ++i) p[kMirror0 + i] = mirror[i];
  double aa[3];
  ceres::RotationMatrixToAngleAxis(camera.Rc().data(), aa);
  p[kTiltX] = aa[0];
  p[kTiltY] = aa[1];
  for (int k = 0; k < 4; ++k) p[kK1 + k] = camera.distortion()[k];
  return p;
}

Camera CameraFromIntrinsics(ModelId model, const IntrinsicParams& p, double rim_radius) {
  Eigen::Matrix3d K;
  K << p[kFx], p[kSkew], p[kCx], 0.0, p[kFy], p[kCy], 0.0, 0.0, 1.0;
  const double tilt[3] = {p[kTiltX], p[kTiltY], 0.0};
  Eigen::Matrix3d Rc;
  ceres::AngleAxisToRotationMatrix(tilt, Rc.data());
  const RadTan d = {p[kK1], p[kK2], p[kP1], p[kP2]};
  switch (model) {
    case ModelId::kHyperbolic:
      return HyperbolicCamera(p[kMirror0], p[kMirror1], K, Rc, rim_radius, d);
    case ModelId::kElliptic:
      return EllipticCamera(p[kMirror0], p[kMirror1], K, Rc, rim_radius, d);
    case ModelId::kParabolic:  // a turn about the axis is a board pose: Rc = I
      return ParabolicCamera(p[kMirror0], K, Eigen::Matrix3d::Identity(), rim_radius, d);
    case ModelId::kUnified:
      break;
  }
  return UnifiedCamera(p[kMirror0], K, d);
}

std::vector<std::optional<PoseParams>> LinearPoses(const Camera& camera,
                                                   const std::vector<BoardView>& views) {
  std::vector<std::optional<PoseParams>> poses;
  for (const BoardView& view : views) {
    const RowMatrixX3d bearings = camera.Bearing(view.corners_px);
    const auto pose = BoardPoseFromBearings(view.board_mm.leftCols<2>(), bearings);
    poses.push_back(pose ? std::optional(PoseParamsFrom(*pose)) : std::nullopt);
  }
  return poses;
}

double LinearPoseScore(const Camera& camera, const std::vector<BoardView>& views, double width_px) {
  const auto poses = LinearPoses(camera, views);
  const double miss = width_px * width_px;
  double score = 0.0;
  for (size_t v = 0; v < views.size(); ++v) {
    if (!poses[v]) {
      score += miss;
      continue;
    }
    const BoardPose pose = BoardPoseFrom(*poses[v]);
    const RowMatrixX3d X = (views[v].board_mm * pose.R.transpose()).rowwise() + pose.t.transpose();
    const RowMatrixX2d u = camera.Project(X);
    std::vector<double> err2(u.rows());
    for (Eigen::Index i = 0; i < u.rows(); ++i) {
      const double e = (u.row(i) - views[v].corners_px.row(i)).squaredNorm();
      err2[i] = std::isfinite(e) ? std::min(e, miss) : miss;
    }
    std::nth_element(err2.begin(), err2.begin() + err2.size() / 2, err2.end());
    score += err2[err2.size() / 2];
  }
  return score;
}

UnifiedCamera SearchUnifiedStart(const std::vector<BoardView>& views, int width, int height,
                                 double xi) {
  // The horizon (z_s = 0) is imaged at radius f / xi: the grid scales with xi.
  const double diagonal = std::hypot(width, height) * xi;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 2) = 0.5 * (width - 1);
  K(1, 2) = 0.5 * (height - 1);
  // 60 steps over a factor 40: neighbours differ by 6 %, well inside the basin of the fit.
  constexpr int kSteps = 60;
  const double lo = 0.05 * diagonal, hi = 2.0 * diagonal;
  double best_score = std::numeric_limits<double>::infinity(), best_f = lo;
  for (int k = 0; k <= kSteps; ++k) {
    const double f = lo * std::pow(hi / lo, static_cast<double>(k) / kSteps);
    K(0, 0) = K(1, 1) = f;
    const double score = LinearPoseScore(UnifiedCamera(xi, K), views, width);
    if (score < best_score) {
      best_score = score;
      best_f = f;
    }
  }
  K(0, 0) = K(1, 1) = best_f;
  return UnifiedCamera(xi, K);
}

}  // namespace omnipolar
