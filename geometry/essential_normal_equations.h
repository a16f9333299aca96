// The normal equations of the linear essential estimate (geometry/essential.h), its hot loop:
// A^T A (9 x 9) of the N x 9 system whose row i is
//   w_i (x2_i (x) x1_i) / (|x1_i| |x2_i|),   row . vec_rowmajor(E) = w_i x2_i^T E x1_i / (|x1_i|
//   |x2_i|)
// (the paper's normalisation to unit bearings; w_i = 1 without weights).
//
// Builds (geometry/simd_dispatch.h): kBaseline everywhere (GCC vector extensions: SSE2 on
// x86-64, AdvSIMD on aarch64) and kAvx2 on x86 (AVX2 + FMA). The FMA build fuses each multiply
// into its add, so its sums differ from the baseline's in the last bits. On every build each
// entry is within (N / 2 + 12) eps of the exact sum, relative to the sum of its terms'
// magnitudes (to first order: a term carries at most 8 roundings, and a term passes through at
// most N / 4 + 1 additions in its lane, 2 in the lane reduction and N / 8 + 1 across blocks);
// the test checks that bound against a long-double reference.
// No NEON build: the baseline's 4-lane vectors become pairs of 2-lane AdvSIMD operations on
// aarch64 already, which is what hand-written NEON would do.
#pragma once

#include <Eigen/Core>

#include "geometry/camera.h"
#include "geometry/simd_dispatch.h"

namespace omnipolar {

// x1, x2: N x 3 rows (bearings or mirror points, any non-zero length), the same N; weights: N
// values or nullptr. level: kAuto for the dispatch rule, a level to run that build (tests,
// benchmarks). Throws std::invalid_argument naming the first pair that is not finite or is zero,
// or for a level the CPU lacks. Thread-safe; allocates nothing.
Eigen::Matrix<double, 9, 9> EssentialNormalEquations(const Eigen::Ref<const RowMatrixX3d>& x1,
                                                     const Eigen::Ref<const RowMatrixX3d>& x2,
                                                     const double* weights,
                                                     SimdLevel level = SimdLevel::kAuto);

}  // namespace omnipolar
