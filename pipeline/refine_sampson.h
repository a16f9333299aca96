// The geometric error that motion refinement minimises: the first-order (Sampson) distance, in
// pixels, of a pair (u1, u2) from the epipolar constraint f = b2(u2)^T E b1(u1) = 0.
//
// The observations carry isotropic Gaussian pixel noise, so the maximum-likelihood residual of a
// pair is its distance in the 4-D pixel space (u1, u2) from the surface f = 0. To first order
// that distance is |f| / |grad f|, with grad f = (J1^T E^T b2, J2^T E b1) and Jk = d bk / d uk,
// the 3x2 Jacobian of the unit bearing with respect to the pixel. The bearings and their
// Jacobians are taken once at the observed pixels (the usual Sampson approximation), so a pair
// costs one 3x3 product per evaluation.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <optional>

#include "geometry/camera.h"
#include "geometry/essential.h"

namespace omnipolar {

// A pixel's unit bearing and its derivative with respect to the pixel (rad / px, 3x2).
struct BearingObservation {
  Eigen::Vector3d bearing;
  Eigen::Matrix<double, 3, 2> jacobian;
};

// Bearing and Jacobian at the real pixel u, the Jacobian by automatic differentiation through
// the lens distortion and the mirror model (Jets through Camera::RayFromPixel and
// mirror_models.h), so that the Sampson error is in the image's real pixels. None where u is not
// on the mirror.
std::optional<BearingObservation> ObserveBearing(const Camera& cam, const Eigen::Vector2d& u);

// The Sampson error (px, signed) of one pair under E = R [t]x, for any scalar T (Ceres Jets).
// R is passed as a 3x3 rotation, t as a unit vector; E b1 = R (t x b1), E^T b2 = (R^T b2) x t.
template <typename T>
T SampsonErrorPx(const Eigen::Matrix<T, 3, 3>& R, const Eigen::Matrix<T, 3, 1>& t,
                 const BearingObservation& o1, const BearingObservation& o2) {
  using std::sqrt;
  const Eigen::Matrix<T, 3, 1> b1 = o1.bearing.cast<T>(), b2 = o2.bearing.cast<T>();
  const Eigen::Matrix<T, 3, 1> e_b1 = R * t.cross(b1);                 // E b1, normal in F2
  const Eigen::Matrix<T, 3, 1> et_b2 = (R.transpose() * b2).cross(t);  // E^T b2, normal in F1
  const T f = b2.dot(e_b1);
  const Eigen::Matrix<T, 2, 1> g1 = o1.jacobian.cast<T>().transpose() * et_b2;
  const Eigen::Matrix<T, 2, 1> g2 = o2.jacobian.cast<T>().transpose() * e_b1;
  // A pair on the epipole has f = 0 and no gradient; the floor (far below any real gradient,
  // which is ~1e-3 rad/px) keeps its residual 0 and its derivative finite.
  const T floor(1e-30);
  return f / sqrt(g1.squaredNorm() + g2.squaredNorm() + floor);
}

// The Sampson error (px, signed) of each pair under `motion` (t is used as a direction), e.g. to
// select inliers with a refined motion. NaN where a pixel is not finite or not on its mirror.
// Throws std::invalid_argument on mismatched counts, a non-rotation R or a zero / non-finite t.
Eigen::VectorXd SampsonErrorsPx(const Motion& motion, const Eigen::Ref<const RowMatrixX2d>& u1,
                                const Eigen::Ref<const RowMatrixX2d>& u2, const Camera& cam1,
                                const Camera& cam2);

}  // namespace omnipolar
