#include "calib/calibrate_fit.h"

#include <algorithm>

#include "calib/calibrate_init.h"
#include "calib/calibrate_residual.h"
#include "calib/model_conversion.h"

namespace omnipolar {
namespace {

// Where a fitted unified xi is outside the (0, 1) of the hyperbolic and elliptic mirrors, the
// start is moved inside it by this much (the model's own fit then takes over).
constexpr double kXiMin = 0.05, kXiMax = 0.995;

double MirrorScale(const CalibrationOptions& o) {
  if (o.mirror_scale_mm) return *o.mirror_scale_mm;
  if (o.initial && o.initial->model() == o.model) return o.initial->mirror_params()[0];
  return 1.0;
}

// Poses of the unified fit in the mirror frame, X_F = D X_unified; the board's own flip
// diag(1, 1, -1) keeps R a rotation and changes nothing on its plane Z = 0.
PoseParams MirrorPose(const PoseParams& unified_pose, const Eigen::Matrix3d& D) {
  BoardPose pose = BoardPoseFrom(unified_pose);
  pose.R = D * pose.R * Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal();
  pose.t = D * pose.t;
  return PoseParamsFrom(pose);
}

}  // namespace

std::vector<int> FreeIntrinsics(ModelId model, const CalibrationOptions& o, bool skew,
                                bool distortion, bool xi) {
  std::vector<int> free = {kFx, kFy, kCx, kCy};
  if (skew) free.push_back(kSkew);
  if (model == ModelId::kHyperbolic || model == ModelId::kElliptic) {
    free.push_back(kMirror1);
    if (!o.fix_tilt) free.insert(free.end(), {kTiltX, kTiltY});
  }
  if (model == ModelId::kUnified && xi) free.push_back(kMirror0);
  if (distortion) free.insert(free.end(), {kK1, kK2, kP1, kP2});
  std::sort(free.begin(), free.end());
  return free;
}

bool XiFree(const CalibrationOptions& o) {
  return o.model == ModelId::kUnified ? !o.fix_xi : o.model != ModelId::kParabolic;
}

FitCandidate FitFrom(IntrinsicParams intrinsics, std::vector<PoseParams> poses,
                     const std::vector<BoardView>& views, const CalibrationOptions& options,
                     bool hold_xi) {
  StageSettings stage;
  stage.loss = options.loss;
  stage.loss_scale_px = options.loss_scale_px;
  stage.max_iterations = options.max_iterations;
  const bool xi_free = XiFree(options);
  if (options.model == ModelId::kUnified && options.fix_xi) intrinsics[kMirror0] = *options.fix_xi;
  if (options.model == ModelId::kParabolic) intrinsics[kMirror0] = 1.0;
  stage.model = ModelId::kUnified;
  stage.free_intrinsics =
      FreeIntrinsics(ModelId::kUnified, options, false, false, xi_free && !hold_xi);
  SolveBoards(views, stage, &intrinsics, &poses);

  const ModelId model = options.model;
  if (model != ModelId::kUnified) {
    if (model != ModelId::kParabolic) {
      const double xi = std::clamp(intrinsics[kMirror0], kXiMin, kXiMax);
      if (xi != intrinsics[kMirror0]) {  // refit the poses with xi inside the mirror's range
        intrinsics[kMirror0] = xi;
        stage.free_intrinsics = FreeIntrinsics(ModelId::kUnified, options, false, false, false);
        SolveBoards(views, stage, &intrinsics, &poses);
      }
    }
    const Camera fitted = CameraFromIntrinsics(ModelId::kUnified, intrinsics);
    const MirrorEquivalent mirror =
        MirrorFromUnified(UnifiedCamera(intrinsics[kMirror0], fitted.K(), fitted.distortion()),
                          model, MirrorScale(options));
    intrinsics = IntrinsicsOf(mirror.camera);
    for (PoseParams& pose : poses) pose = MirrorPose(pose, mirror.mirror_from_unified);
  }
  stage.model = model;
  stage.free_intrinsics = FreeIntrinsics(model, options, !options.fix_skew,
                                         options.distortion == LensDistortion::kRadTan, xi_free);
  if (options.rim) stage.rim = &*options.rim;
  FitCandidate c{intrinsics, poses, {}, stage.free_intrinsics, stage};
  c.report = SolveBoards(views, stage, &c.intrinsics, &c.poses);
  return c;
}

}  // namespace omnipolar
