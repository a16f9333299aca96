#include "geometry/essential_normal_equations.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "geometry/check.h"

namespace omnipolar {
namespace {

using Matrix9d = Eigen::Matrix<double, 9, 9>;

// Rows are gathered in blocks so that A^T A accumulates as small matrix products.
constexpr int kBlockRows = 32;

[[noreturn]] void ThrowBadPair(Eigen::Index i, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  std::ostringstream out;
  out << "point pair " << i
      << " must be finite and non-zero, got x1 = " << FormatMatrix(a.transpose())
      << ", x2 = " << FormatMatrix(b.transpose());
  ThrowInvalid(out.str());
}

// A row's outer product is (b b^T) (x) (a a^T) / (|a|^2 |b|^2), so A^T A is fixed by the 6 x 6
// sums of products of the distinct entries of b b^T and a a^T: 36 products a pair instead of
// 81, and no square root. Pairs are gathered in blocks, one quantity a lane, so the sums
// vectorise.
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

using Accumulate = bool (*)(const double*, Eigen::Index, const double*, Eigen::Index, const double*,
                            Eigen::Index, double*);

// The same loop, built once per instruction set.
bool AccumulateBaseline(const double* x1, Eigen::Index s1, const double* x2, Eigen::Index s2,
                        const double* weights, Eigen::Index n, double* sums) {
  // A minimal sample fills one short block instead of a quarter of a long one.
  return n <= 8 ? AccumulateBlocks<8>(x1, s1, x2, s2, weights, n, sums)
                : AccumulateBlocks<kBlockRows>(x1, s1, x2, s2, weights, n, sums);
}

#if OMNIPOLAR_SIMD_X86
__attribute__((target("avx2,fma"))) bool AccumulateAvx2(const double* x1, Eigen::Index s1,
                                                        const double* x2, Eigen::Index s2,
                                                        const double* weights, Eigen::Index n,
                                                        double* sums) {
  return n <= 8 ? AccumulateBlocks<8>(x1, s1, x2, s2, weights, n, sums)
                : AccumulateBlocks<kBlockRows>(x1, s1, x2, s2, weights, n, sums);
}
#endif

Accumulate Kernel(SimdLevel level) {
#if OMNIPOLAR_SIMD_X86
  if (ChooseSimdLevel({SimdLevel::kBaseline, SimdLevel::kAvx2}, level) == SimdLevel::kAvx2) {
    return AccumulateAvx2;
  }
#else
  ChooseSimdLevel({SimdLevel::kBaseline}, level);  // checks an explicit level
#endif
  return AccumulateBaseline;
}

}  // namespace

Matrix9d EssentialNormalEquations(const Eigen::Ref<const RowMatrixX3d>& x1,
                                  const Eigen::Ref<const RowMatrixX3d>& x2, const double* weights,
                                  SimdLevel level) {
  // Chosen once for kAuto (a RANSAC loop calls this per sample); a failed choice throws again on
  // the next call, since the static is then not initialised.
  static const Accumulate kAutoKernel = Kernel(SimdLevel::kAuto);
  const Accumulate accumulate = level == SimdLevel::kAuto ? kAutoKernel : Kernel(level);
  double sums[36] = {};
  const bool finite = accumulate(x1.data(), x1.outerStride(), x2.data(), x2.outerStride(), weights,
                                 x1.rows(), sums);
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

}  // namespace omnipolar
