// A central catadioptric camera: one mirror model of mirror_models.h with its lens (K, Rc) and an
// optional mirror rim. Conventions (docs/design.md §2): lengths in mm, pixels (u = column, v =
// row), frame F at the effective viewpoint with z along the mirror axis, u ~ K Rc r.
//
// Failure modes: constructors throw std::invalid_argument (Python: ValueError) for bad
// parameters; per-point calls return false (batch calls: NaN rows) where a point is not imaged.
// A Camera is immutable and safe to share between threads.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

#include "geometry/mirror_models.h"

namespace omnipolar {

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX2d = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

inline constexpr double kNoRim = std::numeric_limits<double>::infinity();

class Camera {
 public:
  ModelId model() const { return model_; }
  std::string_view model_name() const;
  // Mirror parameters in the model's order: (a, b), (a, b), (b) or (xi).
  const std::vector<double>& mirror_params() const { return params_; }
  const Eigen::Matrix3d& K() const { return K_; }
  const Eigen::Matrix3d& Rc() const { return Rc_; }
  // Radius (mm, about the mirror axis) beyond which the mirror ends; kNoRim when unbounded.
  double rim_radius() const { return rim_radius_; }

  // The mirror point that images the scene point X (frame F): m = lambda X on the right sheet,
  // inside the rim and in front of the camera. Unified model: the unit sphere point.
  bool MirrorPoint(const Eigen::Vector3d& X, Eigen::Vector3d* m) const;
  // Pixel of a mirror point (no check that m lies on the mirror).
  bool PixelFromMirror(const Eigen::Vector3d& m, Eigen::Vector2d* u) const;
  bool Project(const Eigen::Vector3d& X, Eigen::Vector2d* u) const;
  // Back-projection: the mirror point seen at pixel u (Eqs. 10, 18, 22).
  bool Backproject(const Eigen::Vector2d& u, Eigen::Vector3d* m) const;
  // Unit ray from F towards the scene seen at pixel u.
  bool Bearing(const Eigen::Vector2d& u, Eigen::Vector3d* d) const;
  Eigen::Vector3d BearingFromMirror(const Eigen::Vector3d& m) const;

  // Batches: one row a point, NaN rows where not imaged (or where the input row has a NaN).
  RowMatrixX2d Project(const Eigen::Ref<const RowMatrixX3d>& X) const;
  RowMatrixX3d MirrorPoint(const Eigen::Ref<const RowMatrixX3d>& X) const;
  RowMatrixX3d Backproject(const Eigen::Ref<const RowMatrixX2d>& u) const;
  RowMatrixX3d Bearing(const Eigen::Ref<const RowMatrixX2d>& u) const;

  // The mirror rim as `samples` pixels round the circle (frame-F radius rim_radius on the
  // mirror; for the elliptic mirror without a rim, the edge of its half). Empty when the mirror
  // has no edge (unbounded, or the sphere model).
  RowMatrixX2d RimPixels(int samples = 360) const;

  // The image conic (pixels) of the plane through F with normal n, unscaled: the points whose
  // mirror point lies on the plane, on either sheet of the quadric.
  Eigen::Matrix3d PlaneConic(const Eigen::Vector3d& n) const;

  // Lens: camera ray r (frame F) -> normalised camera coordinates and back. H = Rc^T K^-1 maps
  // homogeneous pixels to rays.
  const Eigen::Matrix3d& RayFromPixelMatrix() const { return H_; }

 protected:
  Camera(ModelId model, std::vector<double> params, const Eigen::Matrix3d& K,
         const Eigen::Matrix3d& Rc, double rim_radius);

 private:
  bool InsideRim(const Eigen::Vector3d& m) const;
  // Mirror point and pixel of X at once; false where X is not imaged.
  bool Image(const Eigen::Vector3d& X, Eigen::Vector3d* m, Eigen::Vector2d* u) const;

  ModelId model_;
  std::vector<double> params_;
  Eigen::Matrix3d K_;
  Eigen::Matrix3d Rc_;
  Eigen::Matrix3d KRc_;
  Eigen::Matrix3d H_;
  double rim_radius_;
};

class HyperbolicCamera : public Camera {
 public:
  HyperbolicCamera(double a, double b, const Eigen::Matrix3d& K,
                   const Eigen::Matrix3d& Rc = Eigen::Matrix3d::Identity(),
                   double rim_radius = kNoRim);
};

class EllipticCamera : public Camera {
 public:
  EllipticCamera(double a, double b, const Eigen::Matrix3d& K,
                 const Eigen::Matrix3d& Rc = Eigen::Matrix3d::Identity(),
                 double rim_radius = kNoRim);
};

// Rc must be a rotation about the mirror axis (the camera is orthographic along it).
class ParabolicCamera : public Camera {
 public:
  ParabolicCamera(double b, const Eigen::Matrix3d& K,
                  const Eigen::Matrix3d& Rc = Eigen::Matrix3d::Identity(),
                  double rim_radius = kNoRim);
};

// OpenCV omnidir: u = K [x_s / (z_s + xi), y_s / (z_s + xi), 1], K with skew, no distortion.
class UnifiedCamera : public Camera {
 public:
  UnifiedCamera(double xi, const Eigen::Matrix3d& K);
};

// Throws std::invalid_argument unless R is a rotation (orthonormal to 1e-9, det +1); `what`
// names the argument in the message.
void CheckRotation(const Eigen::Matrix3d& R, const char* what);

}  // namespace omnipolar
