// The optics of the sim's true camera (sim_truth.h): a perspective lens at C = F' + offset,
// turned by the tilt, with radial-tangential distortion, looking at a hyperbolic or elliptic
// mirror. Off F' the system has no single viewpoint, so every pixel's ray is cast from C and
// reflected where it meets the mirror: the non-central "world" of the sim. It is written apart
// from the alignment's model of the same optics (calib/noncentral_camera.h), which inverts it
// by Newton's method, so that a shared mistake cannot hide: the tests compare the two.
//
// Thread: immutable after construction, safe to share.
#pragma once

#include <Eigen/Core>

#include "capture/sim/sim_truth.h"
#include "geometry/camera.h"

namespace omnipolar::capture {

enum class RayKind { kHousing, kReflection, kScene };

class MirrorOptics {
 public:
  // `camera`: hyperbolic or elliptic with a rim (std::invalid_argument otherwise); the truth's
  // offset, tilt, distortion and camera radius are applied to it (truth.camera is not read:
  // pass TrueBaseCamera()).
  MirrorOptics(const Camera& camera, const SimTruth& truth);

  // The ray of pixel u (u = column, v = row): kHousing where the lens has no ray there (beyond
  // its distortion's fold), the ray misses the mirror's sheet or meets it outside the rim;
  // kReflection where the reflected ray meets the camera's own body (a disc of
  // camera_radius_mm about C, perpendicular to the optical axis); kScene otherwise, with the
  // mirror point (F, mm) in *origin and the reflected unit direction in *direction.
  RayKind CastPixel(const Eigen::Vector2d& u, Eigen::Vector3d* origin,
                    Eigen::Vector3d* direction) const;

  // The pixel at which the lens sees the point p of F directly; false behind the lens or
  // beyond the distortion's fold.
  bool PixelOf(const Eigen::Vector3d& p, Eigen::Vector2d* u) const;

  // The mirror point on the mirror's sheet at radius rho and azimuth phi (F, mm).
  Eigen::Vector3d MirrorPointAt(double rho, double phi) const;

  const Eigen::Vector3d& center() const { return center_; }              // C, in F
  const Eigen::Vector3d& optical_axis() const { return optical_axis_; }  // unit, in F
  double camera_radius_mm() const { return camera_radius_mm_; }
  double rim_radius_mm() const { return rim_radius_; }

 private:
  bool hyperbolic_;
  double a_, b_, e_;
  double rim_radius_;
  Eigen::Matrix3d K_;
  Eigen::Matrix3d K_inv_;
  Eigen::Matrix3d lens_from_mirror_;  // Rc Q^T
  RadTan distortion_;
  bool distorted_;
  Eigen::Vector3d center_;
  Eigen::Vector3d optical_axis_;
  double camera_radius_mm_;
};

}  // namespace omnipolar::capture
