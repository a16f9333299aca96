// A perspective camera misplaced against a hyperbolic or elliptic mirror: its centre is at
// C = F' + offset instead of the mirror's second focus F', and its lens is turned about its own
// centre by the tilt, a rotation vector (x, y, 0) of the mirror frame F: Q = exp([tilt]x). The
// lens frame from F is Rc Q^T (the sim's convention, capture/sim/sim_truth.h), and the lens may
// have OpenCV's radial-tangential distortion: u = K [Distort(c_x / c_z, c_y / c_z); 1] for the
// lens-frame ray c = Rc Q^T (m - C): the distortion given, else the
// nominal camera's own (its LensScale is 1 for both mirrors).
//
// Off F' the system has no single viewpoint, so a scene point is projected by finding the
// mirror point whose reflection of the ray from C passes through it (or leaves along a
// direction, for a point at infinity): a 2-D Newton solve on the mirror's (x, y), started from
// the central (offset-free) mirror point.
//
// The camera's own body (which the mirror shows as the dark disc round the image centre) is a
// disc of camera_radius_mm about C perpendicular to the optical axis Q Rc^T e_z; DiscPixels is
// the image of its edge, the boundary of that dark disc.
//
// Thread: immutable, safe to share; holds a reference to `nominal`, which must outlive it.
#pragma once

#include <Eigen/Core>

#include "geometry/camera.h"
#include "geometry/lens_distortion.h"

namespace omnipolar {

struct Misplacement {
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();  // camera centre - F', frame F
  Eigen::Vector2d tilt_rad = Eigen::Vector2d::Zero();   // the lens's turn about x and y of F
};

class MisplacedCamera {
 public:
  // `nominal`: a HyperbolicCamera or EllipticCamera with a rim (throws std::invalid_argument
  // otherwise); its K and Rc are the lens, `misplacement` the error of the assembly,
  // `distortion` the lens's (on top of K). camera_radius_mm <= 0: 2e tan(12 deg), the sim's.
  MisplacedCamera(const Camera& nominal, const Misplacement& misplacement,
                  const RadTan& distortion = {}, double camera_radius_mm = 0.0);

  // Pixel of a point seen directly by the camera (a mirror point, or its own body's edge).
  // False behind the lens or beyond the distortion's fold.
  bool PixelFromMirror(const Eigen::Vector3d& m, Eigen::Vector2d* u) const;
  // Pixel of the scene direction d (unit, from the mirror towards the scene; a point at
  // infinity). False when the Newton solve leaves the mirror or does not converge.
  bool ProjectDirection(const Eigen::Vector3d& d, Eigen::Vector2d* u) const;
  // Pixel of the finite scene point X (F, mm), through the mirror.
  // `mirror_xy`, when given, is a start for the search on the mirror's (x, y) (NaN: none) and
  // receives the solution: a caller projecting the same point for nearby misplacements (an
  // optimiser's steps) then needs one or two Newton steps instead of a dozen.
  bool ProjectPoint(const Eigen::Vector3d& X, Eigen::Vector2d* u,
                    Eigen::Vector2d* mirror_xy = nullptr) const;
  // The rim (a circle of rim_radius on the mirror) as `samples` pixels; NaN rows where not
  // imaged.
  RowMatrixX2d RimPixels(int samples) const;
  // The edge of the camera's own reflection as `samples` pixels (NaN rows where not imaged);
  // `mirror_xy` (samples x 2) as for ProjectPoint.
  RowMatrixX2d DiscPixels(int samples, RowMatrixX2d* mirror_xy = nullptr) const;

  const Eigen::Vector3d& center() const { return center_; }
  const Eigen::Vector3d& optical_axis() const { return optical_axis_; }
  double camera_radius_mm() const { return camera_radius_mm_; }

 private:
  // Mirror point above (x, y) on the imaged sheet, and the unit normal there.
  Eigen::Vector3d MirrorAt(double x, double y, Eigen::Vector3d* normal) const;
  Eigen::Vector3d Reflected(double x, double y, Eigen::Vector3d* m) const;
  // The Newton solve for the mirror point whose reflection leaves towards `target`: a direction
  // (finite == false) or a point.
  bool Solve(const Eigen::Vector3d& target, bool finite, Eigen::Vector2d* u,
             Eigen::Vector2d* mirror_xy = nullptr) const;

  const Camera& nominal_;
  double a_, b_, e_;
  bool hyperbolic_;
  double rim_radius_;
  double rim_z_;
  Eigen::Vector3d center_;
  Eigen::Matrix3d lens_from_mirror_;  // Rc Q^T
  Eigen::Vector3d optical_axis_;      // Q Rc^T e_z
  RadTan distortion_;
  bool distorted_;
  double camera_radius_mm_;
};

}  // namespace omnipolar
