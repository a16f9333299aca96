#include "calib/board_pose.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace omnipolar {

std::optional<BoardPose> BoardPoseFromBearings(const Eigen::Ref<const RowMatrixX2d>& board_xy,
                                               const Eigen::Ref<const RowMatrixX3d>& bearings) {
  const Eigen::Index n = board_xy.rows();
  if (n < 4 || bearings.rows() != n || !board_xy.allFinite() || !bearings.allFinite()) {
    return std::nullopt;
  }
  // Hartley normalisation of the board coordinates: mm values of hundreds would otherwise
  // dominate the constant column of the system.
  const Eigen::RowVector2d mean = board_xy.colwise().mean();
  const double spread = (board_xy.rowwise() - mean).rowwise().norm().mean();
  if (!(spread > 0.0)) return std::nullopt;
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
  T.topLeftCorner<2, 2>() *= 1.0 / spread;
  T.topRightCorner<2, 1>() = -mean.transpose() / spread;

  // Each corner gives the three rows of [d]x (x^T kron I) h = 0, h = vec(H) row by row.
  Eigen::MatrixXd A(3 * n, 9);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d x = T * board_xy.row(i).transpose().homogeneous();
    const Eigen::Vector3d d = bearings.row(i).transpose();
    Eigen::Matrix3d cross;
    cross << 0, -d.z(), d.y(), d.z(), 0, -d.x(), -d.y(), d.x(), 0;
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) A.block<1, 3>(3 * i + r, 3 * k) = cross(r, k) * x.transpose();
    }
  }
  // The null vector of A from the 9x9 normal matrix: the board coordinates are normalised, so
  // squaring the condition number costs nothing that matters for a start.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(A.transpose() * A);
  const auto& lambda = eig.eigenvalues();  // ascending
  // A one-dimensional null space is needed: the two smallest eigenvalues must differ.
  if (!(lambda(1) > 1e-18 * lambda(8))) return std::nullopt;
  const Eigen::Matrix<double, 9, 1> h = eig.eigenvectors().col(0);
  Eigen::Matrix3d H;
  H << h.segment<3>(0).transpose(), h.segment<3>(3).transpose(), h.segment<3>(6).transpose();
  H = H * T;  // back to board mm

  // The sign that puts the corners in front along their bearings.
  double front = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    front += bearings.row(i).dot(H * board_xy.row(i).transpose().homogeneous());
  }
  if (front < 0.0) H = -H;
  const double scale = 2.0 / (H.col(0).norm() + H.col(1).norm());
  Eigen::Matrix3d M;
  M << H.col(0), H.col(1), H.col(0).cross(H.col(1));
  const Eigen::JacobiSVD<Eigen::Matrix3d> rot(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = rot.matrixU() * rot.matrixV().transpose();
  if (R.determinant() < 0.0) {
    Eigen::Matrix3d U = rot.matrixU();
    U.col(2) *= -1.0;
    R = U * rot.matrixV().transpose();
  }
  BoardPose pose{R, scale * H.col(2)};
  if (!pose.t.allFinite() || !pose.R.allFinite()) return std::nullopt;
  return pose;
}

}  // namespace omnipolar
