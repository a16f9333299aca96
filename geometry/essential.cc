#include "geometry/essential.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <optional>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar {
namespace {

using Matrix9d = Eigen::Matrix<double, 9, 9>;
using Vector9d = Eigen::Matrix<double, 9, 1>;

// A second null direction of the normal equations means the data fit a family of matrices: for
// a pure rotation every R [t]x fits. With exact data its pivot is zero to rounding; noise lifts
// it to ~(noise angle)^2 of the largest.
constexpr double kFamilyTolerance = 1e-12;
// Rows are gathered in blocks so that A^T A accumulates as small matrix products.
constexpr int kBlockRows = 32;
// Inverse iteration: the shift keeps an exactly singular A^T A invertible; iterations stop when
// the vector moves less than kConverged, and fall back to a full eigen-decomposition when the
// two smallest eigenvalues are too close for it to converge quickly.
constexpr double kShift = 1e-15;
constexpr double kConverged = 1e-14;
constexpr int kMaxIterations = 40;

[[noreturn]] void ThrowBadPair(Eigen::Index i, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  std::ostringstream out;
  out << "point pair " << i
      << " must be finite and non-zero, got x1 = " << FormatMatrix(a.transpose())
      << ", x2 = " << FormatMatrix(b.transpose());
  ThrowInvalid(out.str());
}

// A^T A of the N x 9 system with rows (x2 (x) x1) / (|x1| |x2|) (the paper's normalisation to
// unit bearings; row . vec_rowmajor(E) = x2^T E x1 / (|x1| |x2|)). A row's outer product is
// (b b^T) (x) (a a^T) / (|a|^2 |b|^2), so A^T A is fixed by the 6 x 6 sums of products of the
// distinct entries of b b^T and a a^T: 36 products a pair instead of 81, and no square root.
// Pairs are gathered in blocks, one quantity a lane, so the sums vectorise.
constexpr int kSym[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
using Lanes = double __attribute__((vector_size(32)));

// Adds the pairs [0, count) to sums (6 x 6, row-major); false when a pair is not finite or zero.
template <int kBlock>
inline __attribute__((always_inline)) bool AccumulateBlocks(const double* x1, Eigen::Index stride1,
                                                            const double* x2, Eigen::Index stride2,
                                                            const double* weights,
                                                            Eigen::Index count, double* sums) {
  bool finite = true;
  for (Eigen::Index first = 0; first < count; first += kBlock) {
    const int rows = static_cast<int>(std::min<Eigen::Index>(kBlock, count - first));
    alignas(32) double beta[6][kBlock] = {}, alpha[6][kBlock] = {};
    for (int j = 0; j < rows; ++j) {
      const double* a = x1 + (first + j) * stride1;
      const double* b = x2 + (first + j) * stride2;
      const double row_weight = weights ? weights[first + j] : 1.0;
      const double w =
          row_weight * row_weight /
          ((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]));
      finite &= std::isfinite(w) && std::isfinite(a[0] + a[1] + a[2] + b[0] + b[1] + b[2]);
      for (int k = 0; k < 6; ++k) {
        beta[k][j] = w * b[kSym[k][0]] * b[kSym[k][1]];
        alpha[k][j] = a[kSym[k][0]] * a[kSym[k][1]];
      }
    }
    for (int k = 0; k < 6; ++k) {
      Lanes acc[6] = {};
      for (int j = 0; j < kBlock; j += 4) {
        Lanes bk;
        __builtin_memcpy(&bk, &beta[k][j], sizeof bk);
        for (int l = 0; l < 6; ++l) {
          Lanes al;
          __builtin_memcpy(&al, &alpha[l][j], sizeof al);
          acc[l] += bk * al;
        }
      }
      for (int l = 0; l < 6; ++l)
        sums[6 * k + l] += (acc[l][0] + acc[l][1]) + (acc[l][2] + acc[l][3]);
    }
  }
  return finite;
}

// The same loop built for AVX2 + FMA and for the x86-64 baseline, chosen once at run time.
__attribute__((target("avx2,fma"))) bool AccumulateAvx2(const double* x1, Eigen::Index s1,
                                                        const double* x2, Eigen::Index s2,
                                                        const double* weights, Eigen::Index n,
                                                        double* sums) {
  // A minimal sample fills one short block instead of a quarter of a long one.
  return n <= 8 ? AccumulateBlocks<8>(x1, s1, x2, s2, weights, n, sums)
                : AccumulateBlocks<kBlockRows>(x1, s1, x2, s2, weights, n, sums);
}

bool AccumulateBaseline(const double* x1, Eigen::Index s1, const double* x2, Eigen::Index s2,
                        const double* weights, Eigen::Index n, double* sums) {
  // A minimal sample fills one short block instead of a quarter of a long one.
  return n <= 8 ? AccumulateBlocks<8>(x1, s1, x2, s2, weights, n, sums)
                : AccumulateBlocks<kBlockRows>(x1, s1, x2, s2, weights, n, sums);
}

Matrix9d NormalEquations(const Eigen::Ref<const RowMatrixX3d>& x1,
                         const Eigen::Ref<const RowMatrixX3d>& x2, const double* weights) {
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  double sums[36] = {};
  const bool finite = (avx2 ? AccumulateAvx2 : AccumulateBaseline)(
      x1.data(), x1.outerStride(), x2.data(), x2.outerStride(), weights, x1.rows(), sums);
  if (!finite) {
    for (Eigen::Index i = 0; i < x1.rows(); ++i) {
      const Eigen::Vector3d a = x1.row(i).transpose(), b = x2.row(i).transpose();
      if (!(a.allFinite() && b.allFinite() && a.norm() > 0.0 && b.norm() > 0.0)) {
        ThrowBadPair(i, a, b);
      }
    }
  }
  // AtA(3 p1 + q1, 3 p2 + q2) = sum of (b_p1 b_p2) (a_q1 a_q2) w.
  int index[3][3];
  for (int k = 0; k < 6; ++k) index[kSym[k][0]][kSym[k][1]] = index[kSym[k][1]][kSym[k][0]] = k;
  Matrix9d AtA;
  for (int p1 = 0; p1 < 3; ++p1) {
    for (int q1 = 0; q1 < 3; ++q1) {
      for (int p2 = 0; p2 < 3; ++p2) {
        for (int q2 = 0; q2 < 3; ++q2) {
          AtA(3 * p1 + q1, 3 * p2 + q2) = sums[6 * index[p1][p2] + index[q1][q2]];
        }
      }
    }
  }
  return AtA;
}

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
      SmallestEigenvector(NormalEquations(x1, x2, weights ? weights->data() : nullptr));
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
