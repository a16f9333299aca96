// Epipolar conics and epipoles between two central catadioptric cameras (the paper's §4).
// The epipolar plane of u1 has the normal n2 = E x1 in F2 (Eq. 31); its image in camera 2 is
// the conic A2 with u2^T A2 u2 = 0 (Eq. 27), returned symmetric with unit Frobenius norm.
//
// Lens distortion (camera.h): u1, the epipoles and the arcs are real (distorted) pixels; the
// conic A2 is the paper's exact conic in camera 2's undistorted pixels (a distorted image of a
// conic is no conic), so measure a real pixel u2 against it after Camera::UndistortPixel.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "geometry/camera.h"
#include "geometry/essential.h"

namespace omnipolar {

using ConicRows = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;

// The image conic of the plane with normal n as a fixed linear map of n's monomials
// (n1^2, n2^2, n3^2, n1 n2, n1 n3, n2 n3, n1, n2, n3): the hot loop is one small product.
class PlaneConicMap {
 public:
  explicit PlaneConicMap(const Camera& camera);
  // The six distinct entries (a11, a22, a33, a12, a13, a23) of the unnormalised conic.
  Eigen::Matrix<double, 6, 1> Apply(const Eigen::Vector3d& n) const {
    Eigen::Matrix<double, 9, 1> mono;
    mono << n.x() * n.x(), n.y() * n.y(), n.z() * n.z(), n.x() * n.y(), n.x() * n.z(),
        n.y() * n.z(), n.x(), n.y(), n.z();
    return G_ * mono;
  }

 private:
  Eigen::Matrix<double, 6, 9> G_;
};

// The epipolar conic, in image 2's undistorted pixels, of the real pixel u1 in image 1. NaN
// where u1 is not imaged or is an epipole (its epipolar plane is undefined).
Eigen::Matrix3d EpipolarConic(const Eigen::Matrix3d& E, const Eigen::Vector2d& u1,
                              const Camera& cam1, const Camera& cam2);
// Batched: row i holds conic i row-major (9 values); `out` has room for u1.rows() * 9 values.
void EpipolarConics(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX2d>& u1,
                    const Camera& cam1, const Camera& cam2, double* out);
ConicRows EpipolarConics(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX2d>& u1,
                         const Camera& cam1, const Camera& cam2);

// The two epipoles of each image: rows are the images of the directions +d and -d, where d is
// the null vector of E for that image (right: t, for image 1; left: R t, for image 2) with its
// largest component made positive. E fixes d only up to sign, so which row is the other camera's
// centre is not known from E alone. Real pixels; NaN rows where a direction is not imaged.
struct Epipoles {
  Eigen::Matrix2d image1;
  Eigen::Matrix2d image2;
};
Epipoles ComputeEpipoles(const Eigen::Matrix3d& E, const Camera& cam1, const Camera& cam2);

// A polyline (NaN rows separate pieces, real pixels) along the epipolar conic of u1 in image 2:
// the images of directions on the epipolar plane, so under distortion it follows the distorted
// curve, not the conic matrix.
// With the motion it is the physical arc: the images of X2 = R (s d1 - t), s in (0, inf), from
// the epipole of camera 1's centre (s -> 0) to the image of R d1 (s -> inf), kept where imaged.
// Without it (E fixes the motion only up to four choices) it is the imaged part of the whole
// conic, both sides of the epipoles. Empty when u1 is not imaged or is an epipole.
RowMatrixX2d EpipolarArc(const Eigen::Matrix3d& E, const Eigen::Vector2d& u1, const Camera& cam1,
                         const Camera& cam2, const std::optional<Motion>& motion,
                         int samples = 256);

}  // namespace omnipolar
