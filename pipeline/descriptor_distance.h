// Distances between the rows of two descriptor sets: the hot loop of the matcher
// (pipeline/feature_matching.h), which fills a block of the distance matrix at a time. No OpenCV:
// rows are plain bytes, so the kernels build and run on any architecture (the arm64 check runs
// their test under qemu, scripts/cross_check_arm64.sh).
//
// Builds (geometry/simd_dispatch.h), all exact in integers and so identical, bit for bit:
//   Hamming     kBaseline: __builtin_popcountll (x86-64 baseline: a bit-trick count; aarch64:
//               CNT on one 8-byte register a word); kAvx2: the same code with the POPCNT
//               instruction (every AVX2 CPU has it); kNeon: 16 bytes a step, VCNT (vcntq_u8)
//               and a widening pairwise add, one horizontal sum a row pair.
//   squared L2  kBaseline: an integer loop that GCC vectorises at the baseline (SSE2 16-bit
//               multiplies on x86-64; on aarch64 widening subtracts and multiply-adds, USUBL +
//               SMLAL: 6 instructions per 16 bytes); kAvx2: the same loop in 256-bit registers.
//               No NEON build: by hand (VABD, UMULL, UADALP) it is 5 instructions per 16 bytes,
//               not worth a second kernel; the one that would pay is UDOT (ARMv8.2 dot product,
//               1 per 16 bytes after VABD), which the Raspberry Pi 4's Cortex-A72 lacks.
// Threads: the kernels are pure functions; any number may run at once.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "geometry/simd_dispatch.h"

namespace omnipolar {

// Binary descriptors as 64-bit words, each row zero-padded to an even number of words (whole
// 16-byte NEON registers; the padding adds no distance).
struct PackedBits {
  std::vector<std::uint64_t> words;
  int words_per_row = 0;
  int rows = 0;
};

// rows descriptors of bytes_per_row bytes, stride_bytes apart (>= bytes_per_row >= 1).
PackedBits PackBits(const std::uint8_t* data, std::size_t stride_bytes, int rows,
                    int bytes_per_row);

// Byte vectors (such as SIFT's, whole numbers 0..255), rows stride_bytes apart.
struct ByteRows {
  const std::uint8_t* data = nullptr;
  std::size_t stride_bytes = 0;
  int rows = 0;
  int cols = 0;  // bytes a row
  const std::uint8_t* row(int r) const { return data + static_cast<std::size_t>(r) * stride_bytes; }
};

// Fill dist ((r1 - r0) x b.rows, row-major) with the distances of rows [r0, r1) of a to every
// row of b: Hamming bits, or squared Euclidean distances (exact: up to 255^2 x cols < 2^24 for
// cols <= 258, as float; wider rows round to float). a and b have the same width.
using HammingRowsFn = void (*)(const PackedBits& a, int r0, int r1, const PackedBits& b,
                               float* dist);
using SquaredL2RowsFn = void (*)(const ByteRows& a, int r0, int r1, const ByteRows& b, float* dist);

struct HammingKernel {
  SimdLevel level;  // the build chosen (never kAuto)
  HammingRowsFn rows;
};
struct SquaredL2Kernel {
  SimdLevel level;
  SquaredL2RowsFn rows;
};

// The build for `requested` (kAuto: the dispatch rule). Throws std::invalid_argument for a
// level the CPU lacks, or when OMNIPOLAR_SIMD is bad: call it before a parallel loop.
HammingKernel ChooseHammingKernel(SimdLevel requested = SimdLevel::kAuto);
SquaredL2Kernel ChooseSquaredL2Kernel(SimdLevel requested = SimdLevel::kAuto);

}  // namespace omnipolar
