#include "geometry/essential.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <optional>
#include <sstream>

#include "geometry/check.h"
#include "geometry/essential_normal_equations.h"

namespace omnipolar {
namespace {

using Matrix9d = Eigen::Matrix<double, 9, 9>;
using Vector9d = Eigen::Matrix<double, 9, 1>;

// A second null direction of the normal equations means the data fit a family of matrices: for
// a pure rotation every R [t]x fits. With exact data its pivot is zero to rounding; noise lifts
// it to ~(noise angle)^2 of the largest.
constexpr double kFamilyTolerance = 1e-12;
// Inverse iteration: the shift keeps an exactly singular A^T A invertible; iterations stop when
// the vector moves less than kConverged, and fall back to a full eigen-decomposition when the
// two smallest eigenvalues are too close for it to converge quickly.
constexpr double kShift = 1e-15;
constexpr double kConverged = 1e-14;
constexpr int kMaxIterations = 40;

// The eigenvector of the smallest eigenvalue of the positive semi-definite AtA; none when a
// second eigenvalue is zero too (the data fit a family of matrices).
std::optional<Vector9d> SmallestEigenvector(const Matrix9d& AtA) {
  const double trace = AtA.trace();
  const Eigen::LDLT<Matrix9d> ldlt(AtA + kShift * trace * Matrix9d::Identity());
  // Diagonal pivoting makes the factorisation rank-revealing for a semi-definite matrix.
  const Vector9d D = ldlt.vectorD();
  const int null_pivots = (D.array() <= kFamilyTolerance * D.maxCoeff()).count();
  if (null_pivots >= 2) return std::nullopt;
  // A dense start with no structure, so it is not orthogonal to the answer.
  Vector9d x;
  x << 0.61, -0.37, 0.82, 0.13, -0.95, 0.44, -0.29, 0.71, 0.58;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    Vector9d next = ldlt.solve(x);
    next.normalize();
    if (next.dot(x) < 0.0) next = -next;
    const double moved = (next - x).norm();
    x = next;
    if (moved < kConverged) return x;
  }
  const Eigen::SelfAdjointEigenSolver<Matrix9d> eigen(AtA);
  return eigen.eigenvectors().col(0);
}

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
    ThrowInvalid(
        "t must be non-zero: with no translation between the cameras there is no "
        "epipolar geometry, got t = " +
        FormatMatrix(t.transpose()));
  }
  return R * Skew(t);
}

Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& F) {
  // U diag(1, 1, 0) V^T without a 3 x 3 SVD: V's null column v3 is the eigenvector of F^T F
  // with the smallest eigenvalue (closed form, well separated for any F near rank 2), and on
  // its complement [v1 v2] the orthonormal factor of G = F [v1 v2] is G (G^T G)^-1/2.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen;
  eigen.computeDirect(F.transpose() * F);
  const Eigen::Vector3d v3 = eigen.eigenvectors().col(0);
  const Eigen::Vector3d v1 = v3.unitOrthogonal(), v2 = v3.cross(v1);
  Eigen::Matrix<double, 3, 2> G;
  G << F * v1, F * v2;
  const Eigen::Matrix2d M = G.transpose() * G;
  const double root_det = std::sqrt(std::max(0.0, M.determinant()));
  const double scale = std::sqrt(M.trace() + 2.0 * root_det);
  if (!(root_det > 1e-12 * M.trace())) {
    // Rank one or less: no unique nearest essential matrix, the SVD picks one.
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Vector3d singular(1.0, 1.0, 0.0);
    return svd.matrixU() * singular.asDiagonal() * svd.matrixV().transpose() / std::sqrt(2.0);
  }
  // sqrt(M) = (M + sqrt(det M) I) / sqrt(trace M + 2 sqrt(det M)) for a 2 x 2 SPD matrix.
  const Eigen::Matrix2d root = (M + root_det * Eigen::Matrix2d::Identity()) / scale;
  const Eigen::Matrix<double, 3, 2> Q = G * root.inverse();
  return (Q.col(0) * v1.transpose() + Q.col(1) * v2.transpose()) / std::sqrt(2.0);
}

Eigen::Matrix3d EstimateEssential(const Eigen::Ref<const RowMatrixX3d>& x1,
                                  const Eigen::Ref<const RowMatrixX3d>& x2) {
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
  const std::optional<Eigen::Matrix3d> E = TryEstimateEssential(x1, x2);
  if (!E) {
    ThrowInvalid(
        "the correspondences fit more than one essential matrix: the baseline is zero "
        "(a pure rotation, no epipolar geometry) or the points are degenerate");
  }
  return *E;
}

std::optional<Eigen::Matrix3d> TryEstimateEssential(const Eigen::Ref<const RowMatrixX3d>& x1,
                                                    const Eigen::Ref<const RowMatrixX3d>& x2,
                                                    const Eigen::VectorXd* weights) {
  const std::optional<Vector9d> e =
      SmallestEigenvector(EssentialNormalEquations(x1, x2, weights ? weights->data() : nullptr));
  if (!e) return std::nullopt;
  Eigen::Matrix3d F;
  F << (*e)(0), (*e)(1), (*e)(2), (*e)(3), (*e)(4), (*e)(5), (*e)(6), (*e)(7), (*e)(8);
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
