// The reprojection residual of one board corner, templated on the mirror model so that Ceres
// differentiates through the same kernels (mirror_models.h) as Camera::Project.
//
// Image formation: X = R(pose) X_board + t, m = MirrorFromScene(X), r = RayFromMirror(m),
// r_c = Rc r with Rc = exp([tilt_x, tilt_y, 0]) (a turn about the axis is absorbed by the board
// poses), w = r_c / r_c.z, then OpenCV's radial-tangential distortion (k1, k2, p1, p2) on
// w / LensScale (the lens of camera.h: 1, or b for the parabolic camera) and
// u = [fx s cx; 0 fy cy] w_d. For the unified model this is cv::omnidir's projection exactly; for
// every model it is Camera::Project of CameraFromIntrinsics (calibrate_init.h).
#pragma once

#include <ceres/rotation.h>

#include <Eigen/Core>

#include "geometry/lens_distortion.h"

namespace omnipolar {

// One intrinsics block for every model; entries a model does not use are held constant.
enum IntrinsicIndex : int {
  kFx = 0,
  kFy,
  kSkew,
  kCx,
  kCy,
  kMirror0,
  kMirror1,  // the model's mirror parameters in its order: (a, b), (b, -), (xi, -)
  kTiltX,
  kTiltY,  // Rc as an angle-axis vector (rad) in the plane z = 0
  kK1,
  kK2,
  kP1,
  kP2,  // radial-tangential distortion of the lens
  kNumIntrinsics
};

template <typename Model>
struct BoardCornerResidual {
  BoardCornerResidual(const Eigen::Vector2d& corner_px, const Eigen::Vector3d& board_mm)
      : corner_px_(corner_px), board_mm_(board_mm) {}

  // pose: angle-axis (3) then translation (3, mm), X_F = R X_board + t.
  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, T* residual) const {
    const T board[3] = {T(board_mm_.x()), T(board_mm_.y()), T(board_mm_.z())};
    T X[3];
    ceres::AngleAxisRotatePoint(pose, board, X);
    for (int i = 0; i < 3; ++i) X[i] += pose[3 + i];
    const T* mirror = intrinsics + kMirror0;
    T m[3], r[3];
    if (!Model::MirrorFromScene(mirror, X, m)) return false;
    Model::RayFromMirror(mirror, m, r);
    const T tilt[3] = {intrinsics[kTiltX], intrinsics[kTiltY], T(0)};
    T rc[3];
    ceres::AngleAxisRotatePoint(tilt, r, rc);
    if (!(rc[2] > T(0))) return false;
    T xd, yd;
    DistortScaled(intrinsics + kK1, Model::LensScale(mirror), rc[0] / rc[2], rc[1] / rc[2], &xd,
                  &yd);
    residual[0] = intrinsics[kFx] * xd + intrinsics[kSkew] * yd + intrinsics[kCx] - corner_px_.x();
    residual[1] = intrinsics[kFy] * yd + intrinsics[kCy] - corner_px_.y();
    return true;
  }

 private:
  Eigen::Vector2d corner_px_;
  Eigen::Vector3d board_mm_;
};

}  // namespace omnipolar
