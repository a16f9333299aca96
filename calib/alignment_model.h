// A perspective camera misplaced against a hyperbolic or elliptic mirror: its centre is at
// C = F' + offset instead of the mirror's second focus F', and it is tilted by a small rotation
// about x and y on top of the nominal Rc. Off F' the system has no single viewpoint, so a
// scene direction is projected by finding the mirror point whose reflection of the ray from C
// leaves along that direction: a 2-D Newton solve on the mirror's (x, y), started from the
// central (offset-free) mirror point. Pixels: u ~ K R(tilt) Rc (m - C), through the nominal
// lens's distortion when it has one.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "geometry/camera.h"

namespace omnipolar {

struct Misplacement {
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();  // camera centre - F', frame F
  Eigen::Vector2d tilt_rad = Eigen::Vector2d::Zero();   // rotation vector (x, y, 0) of the camera
};

class MisplacedCamera {
 public:
  // `nominal`: a HyperbolicCamera or EllipticCamera with a rim (throws std::invalid_argument
  // otherwise); its K and Rc are the lens, `misplacement` the error of the assembly.
  MisplacedCamera(const Camera& nominal, const Misplacement& misplacement);

  // Pixel of a point on (or off) the mirror seen directly by the camera.
  bool PixelFromMirror(const Eigen::Vector3d& m, Eigen::Vector2d* u) const;
  // Pixel of the scene direction d (unit, from the mirror towards the scene; a point at
  // infinity). False when the Newton solve leaves the mirror or does not converge.
  bool ProjectDirection(const Eigen::Vector3d& d, Eigen::Vector2d* u) const;
  // The rim (a circle of rim_radius on the mirror) as `samples` pixels.
  RowMatrixX2d RimPixels(int samples) const;

  const Eigen::Vector3d& center() const { return center_; }

 private:
  // Mirror point above (x, y) on the imaged sheet, and the unit normal there.
  Eigen::Vector3d MirrorAt(double x, double y, Eigen::Vector3d* normal) const;
  Eigen::Vector3d Reflected(double x, double y) const;

  const Camera& nominal_;
  double a_, b_, e_;
  bool hyperbolic_;
  double rim_z_;
  Eigen::Vector3d center_;
  Eigen::Matrix3d KR_;      // K R(tilt) Rc
  Eigen::Matrix3d R_lens_;  // R(tilt) Rc: frame F -> the lens frame
};

}  // namespace omnipolar
