// A central catadioptric camera: one mirror model of mirror_models.h with its lens (K, Rc, and
// radial-tangential distortion) and an optional mirror rim. Conventions (docs/design.md §2):
// lengths in mm, pixels (u = column, v = row), frame F at the effective viewpoint with z along the
// mirror axis; the camera ray r of a mirror point is seen in the lens frame as c = Rc r, at the
// lens point w = (c_x, c_y) / c_z, distorted (lens_distortion.h, on w / LensScale: see
// mirror_models.h) to w_d, at the pixel u = K [w_d; 1]. Without distortion u ~ K Rc r.
//
// Pixels: every call takes and returns the real (distorted) pixels of the image, except where a
// name or comment says "undistorted pixels": those of the same camera without its distortion,
// u' = K [w; 1], in which the epipolar conics are exact conics (PlaneConic, epipolar.h).
// UndistortPixel / DistortPixel map between the two. A distorted camera images only the lens's
// valid field (lens_distortion.h: inside the radial fold, where the map is one-to-one); a point
// beyond it is not imaged, and a pixel that no point of the field distorts to has no ray.
//
// Failure modes: constructors throw std::invalid_argument (Python: ValueError) for bad
// parameters; per-point calls return false (batch calls: NaN rows) where a point is not imaged.
// A Camera is immutable and safe to share between threads.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "geometry/lens_distortion.h"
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
  // The lens distortion (k1, k2, p1, p2); all zero when there is none.
  const RadTan& distortion() const { return distortion_; }
  bool has_distortion() const { return distorted_; }
  // The scale of the lens point that the distortion divides by: 1, or b (mm) for the parabolic
  // camera's orthographic lens (mirror_models.h).
  double lens_scale() const { return lens_scale_; }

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

  // The image conic, in undistorted pixels, of the plane through F with normal n, unscaled: the
  // points whose mirror point lies on the plane, on either sheet of the quadric.
  Eigen::Matrix3d PlaneConic(const Eigen::Vector3d& n) const;

  // Real pixels <-> undistorted pixels (the same camera without its distortion, where conics
  // are exact). False where u is outside the lens's valid field. Identity without distortion.
  bool UndistortPixel(const Eigen::Vector2d& u, Eigen::Vector2d* undistorted) const;
  bool DistortPixel(const Eigen::Vector2d& undistorted, Eigen::Vector2d* u) const;
  RowMatrixX2d UndistortPixel(const Eigen::Ref<const RowMatrixX2d>& u) const;
  RowMatrixX2d DistortPixel(const Eigen::Ref<const RowMatrixX2d>& undistorted) const;

  // Lens: H = Rc^T K^-1 maps homogeneous undistorted pixels to camera rays in F.
  const Eigen::Matrix3d& RayFromPixelMatrix() const { return H_; }
  // The camera ray v in F (what the models' MirrorFromRay takes) seen at the real pixel u; false
  // outside the lens's field. Templated so that Ceres Jets pass through: the undistortion is
  // solved on the scalar part and its derivative is the inverse of the distortion's Jacobian
  // (one Newton step on the Jets from the solution), exact to first order.
  template <typename T>
  bool RayFromPixel(const Eigen::Matrix<T, 2, 1>& u, Eigen::Matrix<T, 3, 1>* v) const;
  // The pixel of a ray c in the lens frame (c = Rc r), through the distortion; false when c
  // points backwards or leaves the lens's field.
  bool PixelFromLensRay(const Eigen::Vector3d& c, Eigen::Vector2d* u) const;

 protected:
  Camera(ModelId model, std::vector<double> params, const Eigen::Matrix3d& K,
         const Eigen::Matrix3d& Rc, double rim_radius, const RadTan& distortion);

 private:
  bool InsideRim(const Eigen::Vector3d& m) const;
  // Mirror point and pixel of X at once; false where X is not imaged.
  bool Image(const Eigen::Vector3d& X, Eigen::Vector3d* m, Eigen::Vector2d* u) const;
  // Lens point w (c_xy / c_z) <-> distorted lens point, inside the field only.
  bool DistortLens(const Eigen::Vector2d& w, Eigen::Vector2d* w_d) const;
  bool UndistortLens(const Eigen::Vector2d& w_d, Eigen::Vector2d* w) const;

  ModelId model_;
  std::vector<double> params_;
  Eigen::Matrix3d K_;
  Eigen::Matrix3d Rc_;
  Eigen::Matrix3d KRc_;
  Eigen::Matrix3d H_;
  Eigen::Matrix3d K_inv_;
  double rim_radius_;
  RadTan distortion_;
  bool distorted_;
  double lens_scale_;
  double fold_radius2_;  // of the normalised w / lens_scale_ (lens_distortion.h)
};

template <typename T>
bool Camera::RayFromPixel(const Eigen::Matrix<T, 2, 1>& u, Eigen::Matrix<T, 3, 1>* v) const {
  const Eigen::Matrix<T, 3, 1> pixel(u.x(), u.y(), T(1));
  if (!distorted_) {
    *v = H_.cast<T>() * pixel;
    return true;
  }
  const Eigen::Matrix<T, 3, 1> n = K_inv_.cast<T>() * pixel;
  const Eigen::Matrix<T, 2, 1> w_d = n.template head<2>() / n.z();
  Eigen::Vector2d w0;
  if (!UndistortLens(Eigen::Vector2d(ValueOf(w_d.x()), ValueOf(w_d.y())), &w0)) return false;
  if constexpr (std::is_same_v<T, double>) {
    *v = Rc_.transpose() * w0.homogeneous();
  } else {
    // w = w0 - J^-1 (D(w0) - w_d): the value stays w0 (D(w0) = w_d to rounding), the
    // derivative is J^-1 dw_d. J is the Jacobian of the scaled distortion, which equals the
    // unscaled one at w0 / scale.
    Eigen::Vector2d at_w0;
    DistortScaled(distortion_.data(), lens_scale_, w0.x(), w0.y(), &at_w0.x(), &at_w0.y());
    const Eigen::Matrix2d J_inv =
        DistortJacobian(distortion_.data(), w0.x() / lens_scale_, w0.y() / lens_scale_).inverse();
    const Eigen::Matrix<T, 2, 1> w = w0.cast<T>() - J_inv.cast<T>() * (at_w0.cast<T>() - w_d);
    *v = Rc_.transpose().cast<T>() * Eigen::Matrix<T, 3, 1>(w.x(), w.y(), T(1));
  }
  return true;
}

class HyperbolicCamera : public Camera {
 public:
  HyperbolicCamera(double a, double b, const Eigen::Matrix3d& K,
                   const Eigen::Matrix3d& Rc = Eigen::Matrix3d::Identity(),
                   double rim_radius = kNoRim, const RadTan& distortion = {});
};

class EllipticCamera : public Camera {
 public:
  EllipticCamera(double a, double b, const Eigen::Matrix3d& K,
                 const Eigen::Matrix3d& Rc = Eigen::Matrix3d::Identity(),
                 double rim_radius = kNoRim, const RadTan& distortion = {});
};

// Rc must be a rotation about the mirror axis (the camera is orthographic along it).
class ParabolicCamera : public Camera {
 public:
  ParabolicCamera(double b, const Eigen::Matrix3d& K,
                  const Eigen::Matrix3d& Rc = Eigen::Matrix3d::Identity(),
                  double rim_radius = kNoRim, const RadTan& distortion = {});
};

// OpenCV omnidir: u = K [D(x_s / (z_s + xi), y_s / (z_s + xi)); 1], K with skew, D OpenCV's
// radial-tangential distortion (cv::omnidir::projectPoints exactly).
class UnifiedCamera : public Camera {
 public:
  UnifiedCamera(double xi, const Eigen::Matrix3d& K, const RadTan& distortion = {});
};

// The camera of this model with these parameters (in the model's order), the lens and the rim
// (ignored by the unified model, which has neither Rc nor rim and needs Rc = I): what a stored
// camera record is read back into. Throws std::invalid_argument on a wrong parameter count and
// on every check of the model's constructor.
Camera MakeCamera(ModelId model, const std::vector<double>& params, const Eigen::Matrix3d& K,
                  const Eigen::Matrix3d& Rc, double rim_radius, const RadTan& distortion);

// Throws std::invalid_argument unless R is a rotation (orthonormal to 1e-9, det +1); `what`
// names the argument in the message.
void CheckRotation(const Eigen::Matrix3d& R, const char* what);

}  // namespace omnipolar
