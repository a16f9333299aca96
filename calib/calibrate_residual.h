// The reprojection residual of one board corner, templated on the mirror model so that Ceres
// differentiates through the same kernels (mirror_models.h) as Camera::Project.
//
// Image formation: X = R(pose) X_board + t, m = MirrorFromScene(X), r = RayFromMirror(m),
// r_c = Rc r with Rc = exp([tilt_x, tilt_y, 0]) (a turn about the axis is absorbed by the board
// poses), w = r_c / r_c.z, then OpenCV's radial-tangential distortion (k1, k2, p1, p2) on
// w / LensScale (the lens of camera.h: 1, or b for the parabolic camera) and
// u = [fx s cx; 0 fy cy] w_d. For the unified model this is cv::omnidir's projection exactly; for
// every model it is Camera::Project of CameraFromIntrinsics (calibrate_init.h). The rim's
// residual images a point of the mirror itself through the same lens.
#pragma once

#include <ceres/rotation.h>

#include <Eigen/Core>
#include <cmath>
#include <type_traits>

#include "calib/calibrate.h"
#include "geometry/lens_distortion.h"
#include "geometry/mirror_models.h"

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

// The pixel of a point m on the mirror (mirror frame): the ray to it from the lens centre, the
// lens tilt, the distortion and K; false where the lens does not image it.
template <typename Model, typename T>
bool PixelFromMirrorPoint(const T* intrinsics, const T* m, T* u) {
  const T* mirror = intrinsics + kMirror0;
  T r[3];
  Model::RayFromMirror(mirror, m, r);
  const T tilt[3] = {intrinsics[kTiltX], intrinsics[kTiltY], T(0)};
  T rc[3];
  ceres::AngleAxisRotatePoint(tilt, r, rc);
  if (!(rc[2] > T(0))) return false;
  T xd, yd;
  DistortScaled(intrinsics + kK1, Model::LensScale(mirror), rc[0] / rc[2], rc[1] / rc[2], &xd, &yd);
  u[0] = intrinsics[kFx] * xd + intrinsics[kSkew] * yd + intrinsics[kCx];
  u[1] = intrinsics[kFy] * yd + intrinsics[kCy];
  return true;
}

template <typename Model>
struct BoardCornerResidual {
  BoardCornerResidual(const Eigen::Vector2d& corner_px, const Eigen::Vector3d& board_mm)
      : corner_px_(corner_px), board_mm_(board_mm) {}

  // pose: angle-axis (3) then translation (3, mm), X_F = R X_board + t.
  template <typename T>
  bool operator()(const T* intrinsics, const T* pose, T* residual) const {
    const T board[3] = {T(board_mm_.x()), T(board_mm_.y()), T(board_mm_.z())};
    return ImageOf(intrinsics, pose, board, residual);
  }

  const Eigen::Vector3d& board_mm() const { return board_mm_; }

  // The residual of the corner at P (mm) in a frame that `pose` maps to the mirror frame: the
  // board's own (above) or a scene's (calibrate_scene.cc).
  template <typename T>
  bool ImageOf(const T* intrinsics, const T* pose, const T* P, T* residual) const {
    T X[3];
    ceres::AngleAxisRotatePoint(pose, P, X);
    for (int i = 0; i < 3; ++i) X[i] += pose[3 + i];
    T m[3], u[2];
    if (!Model::MirrorFromScene(intrinsics + kMirror0, X, m)) return false;
    if (!PixelFromMirrorPoint<Model>(intrinsics, m, u)) return false;
    residual[0] = u[0] - corner_px_.x();
    residual[1] = u[1] - corner_px_.y();
    return true;
  }

 private:
  Eigen::Vector2d corner_px_;
  Eigen::Vector3d board_mm_;
};

// The rim's samples in a fit: this many azimuths, each a residual as heavy as a corner's
// coordinate. The circle's centre then weighs as ~36 corners per axis, about what its accuracy
// (~0.05 px from 360 edge points) against a corner's (~0.2 px) is worth.
inline constexpr int kRimSamples = 72;

// Height (mm, mirror frame) of the mirror at radius r about its axis: the branch the camera
// images (camera.cc's RimPixels).
template <typename Model, typename T>
T MirrorHeightAt(const T* p, double r) {
  using std::sqrt;
  const double r2 = r * r;
  if constexpr (std::is_same_v<Model, HyperbolicModel>) {
    return p[0] * sqrt(T(1) + T(r2) / (p[1] * p[1])) - sqrt(p[0] * p[0] + p[1] * p[1]);
  } else if constexpr (std::is_same_v<Model, EllipticModel>) {
    return p[0] * sqrt(T(1) - T(r2) / (p[1] * p[1])) - sqrt(p[0] * p[0] - p[1] * p[1]);
  } else {
    static_assert(std::is_same_v<Model, ParabolicModel>, "the unified model has no rim");
    return T(r2) / (T(2) * p[0]) - p[0] / T(2);
  }
}

// One rim sample: the rim's point at azimuth phi, imaged, lies on the fitted circle (residual:
// its distance from the circle's centre minus the radius, px).
template <typename Model>
struct RimResidual {
  RimResidual(const RimObservation& rim, double phi) : rim_(rim), phi_(phi) {}

  template <typename T>
  bool operator()(const T* intrinsics, T* residual) const {
    using std::sqrt;
    const double r = rim_.rim_radius_mm;
    if constexpr (std::is_same_v<Model, EllipticModel>) {
      if (!(T(r) < intrinsics[kMirror1])) return false;  // the ellipse ends at b
    }
    const T m[3] = {T(r * std::cos(phi_)), T(r * std::sin(phi_)),
                    MirrorHeightAt<Model>(intrinsics + kMirror0, r)};
    T u[2];
    if (!PixelFromMirrorPoint<Model>(intrinsics, m, u)) return false;
    const T du = u[0] - rim_.center_px.x(), dv = u[1] - rim_.center_px.y();
    residual[0] = sqrt(du * du + dv * dv) - rim_.radius_px;
    return true;
  }

 private:
  RimObservation rim_;
  double phi_;
};

}  // namespace omnipolar
