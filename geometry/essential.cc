#include "geometry/essential.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar {
namespace {

constexpr double kFamilyTolerance = 1e-12;

}  // namespace

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0.0, -v.z(), v.y(),  //
      v.z(), 0.0, -v.x(),   //
      -v.y(), v.x(), 0.0;
  return S;
}

Eigen::Matrix3d EssentialFromMotion(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  CheckRotation(R, "R");
  CheckFinite(t, "t");
  if (!(t.norm() > 0.0)) {
    ThrowInvalid("t must be non-zero: with no translation between the cameras there is no "
                 "epipolar geometry, got t = " + FormatMatrix(t.transpose()));
  }
  return R * Skew(t);
}

Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& F) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d singular(1.0, 1.0, 0.0);
  return svd.matrixU() * singular.asDiagonal() * svd.matrixV().transpose() / std::sqrt(2.0);
}

Eigen::Matrix3d EstimateEssential(const Eigen::Ref<const RowMatrixX3d>& x1, const Eigen::Ref<const RowMatrixX3d>& x2) {
  if (x1.rows() != x2.rows()) {
    std::ostringstream out;
    out << "x1 and x2 must have the same number of points, got " << x1.rows() << " and "
        << x2.rows();
    ThrowInvalid(out.str());
  }
  if (x1.rows() < 8) {
    std::ostringstream out;
    out << "the linear essential estimate needs >= 8 point pairs, got " << x1.rows();
    ThrowInvalid(out.str());
  }
  // Normal equations of the N x 9 system, accumulated in place: the TLSQ solution is the
  // eigenvector of A^T A with the smallest eigenvalue. With unit rows the conditioning is that
  // of the bearings' spread, far from where squaring it would cost accuracy.
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (Eigen::Index i = 0; i < x1.rows(); ++i) {
    const Eigen::Vector3d a = x1.row(i).transpose();
    const Eigen::Vector3d b = x2.row(i).transpose();
    const double na = a.norm(), nb = b.norm();
    if (!(na > 0.0) || !(nb > 0.0) || !std::isfinite(na * nb)) {
      std::ostringstream out;
      out << "point pair " << i << " must be finite and non-zero, got x1 = "
          << FormatMatrix(a.transpose()) << ", x2 = " << FormatMatrix(b.transpose());
      ThrowInvalid(out.str());
    }
    Eigen::Matrix<double, 9, 1> row;
    // row . vec_rowmajor(E) = b^T E a
    const Eigen::Vector3d au = a / na;
    const Eigen::Vector3d bu = b / nb;
    for (int r = 0; r < 3; ++r) row.segment<3>(3 * r) = bu(r) * au;
    AtA.selfadjointView<Eigen::Lower>().rankUpdate(row);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eigen(AtA);
  // A second null direction means the data fit a family of matrices: for a pure rotation every
  // R [t]x fits. With exact data it is zero to rounding; noise lifts it to ~(noise angle)^2.
  if (eigen.eigenvalues()(1) <= kFamilyTolerance * eigen.eigenvalues()(8)) {
    ThrowInvalid("the correspondences fit more than one essential matrix: the baseline is zero "
                 "(a pure rotation, no epipolar geometry) or the points are degenerate");
  }
  const Eigen::Matrix<double, 9, 1> e = eigen.eigenvectors().col(0);
  Eigen::Matrix3d F;
  F << e(0), e(1), e(2), e(3), e(4), e(5), e(6), e(7), e(8);
  return ProjectToEssential(F);
}

std::array<Motion, 4> DecomposeEssential(const Eigen::Matrix3d& E) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  Eigen::Matrix3d V = svd.matrixV();
  if (U.determinant() < 0) U = -U;
  if (V.determinant() < 0) V = -V;
  Eigen::Matrix3d W;
  W << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  // E = R [t]x: the right null vector of E is t.
  const Eigen::Vector3d t = V.col(2);
  const Eigen::Matrix3d Ra = U * W * V.transpose();
  const Eigen::Matrix3d Rb = U * W.transpose() * V.transpose();
  return {Motion{Ra, t}, Motion{Ra, -t}, Motion{Rb, t}, Motion{Rb, -t}};
}

Motion SelectMotion(const Eigen::Matrix3d& E, const Eigen::Ref<const RowMatrixX3d>& x1,
                    const Eigen::Ref<const RowMatrixX3d>& x2, int* votes) {
  if (x1.rows() != x2.rows() || x1.rows() == 0) {
    std::ostringstream out;
    out << "x1 and x2 must hold the same number (> 0) of bearings, got " << x1.rows() << " and "
        << x2.rows();
    ThrowInvalid(out.str());
  }
  const std::array<Motion, 4> candidates = DecomposeEssential(E);
  int best = -1, best_votes = -1;
  for (int k = 0; k < 4; ++k) {
    const Motion& m = candidates[k];
    int in_front = 0;
    for (Eigen::Index i = 0; i < x1.rows(); ++i) {
      // s d1 - t = r R^T d2: the depths s, r along both rays, in the least-squares sense.
      Eigen::Matrix<double, 3, 2> A;
      A.col(0) = x1.row(i).transpose();
      A.col(1) = -(m.R.transpose() * x2.row(i).transpose());
      const Eigen::Vector2d depths = (A.transpose() * A).ldlt().solve(A.transpose() * m.t);
      in_front += depths(0) > 0.0 && depths(1) > 0.0;
    }
    if (in_front > best_votes) best = k, best_votes = in_front;
  }
  if (votes) *votes = best_votes;
  return candidates[best];
}

}  // namespace omnipolar
