#include "pipeline/descriptor_distance.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace omnipolar {
namespace {

// Random bytes, rows `stride` apart (the bytes between rows are garbage the kernels must skip).
std::vector<std::uint8_t> RandomBytes(int rows, std::size_t stride, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<std::uint8_t> data(rows * stride);
  for (std::uint8_t& v : data) v = static_cast<std::uint8_t>(byte(rng));
  return data;
}

int ReferenceHamming(const std::uint8_t* x, const std::uint8_t* y, int bytes) {
  int bits = 0;
  for (int k = 0; k < bytes; ++k) {
    for (int bit = 0; bit < 8; ++bit) bits += ((x[k] ^ y[k]) >> bit) & 1;
  }
  return bits;
}

int ReferenceSquaredL2(const std::uint8_t* x, const std::uint8_t* y, int bytes) {
  int sum = 0;
  for (int k = 0; k < bytes; ++k) sum += (x[k] - y[k]) * (x[k] - y[k]);
  return sum;
}

// Widths: ORB's 32 bytes, AKAZE's 61, SIFT's 128, and ragged ones (1, 7, 17, 200) that leave a
// partial 8- or 16-byte step. Rows r0..r1 from the middle of set a, so the offsets count.
constexpr int kWidths[] = {1, 7, 17, 32, 61, 64, 128, 200};
constexpr int kRowsA = 37, kRowsB = 23, kR0 = 5, kR1 = 29;

// Every build the CPU runs gives each exact distance: integers, so bit for bit the same.
TEST(DescriptorDistance, EveryHammingBuildGivesTheExactBitCount) {
  for (int width : kWidths) {
    const std::size_t stride = width + 3;
    const std::vector<std::uint8_t> a = RandomBytes(kRowsA, stride, width);
    const std::vector<std::uint8_t> b = RandomBytes(kRowsB, stride, 100 + width);
    const PackedBits pa = PackBits(a.data(), stride, kRowsA, width);
    const PackedBits pb = PackBits(b.data(), stride, kRowsB, width);
    EXPECT_EQ(pa.words_per_row % 2, 0);
    for (SimdLevel level : SupportedSimdLevels()) {
      const HammingKernel kernel = ChooseHammingKernel(level);
      std::vector<float> dist((kR1 - kR0) * kRowsB, -1.0f);
      kernel.rows(pa, kR0, kR1, pb, dist.data());
      int wrong = 0;
      for (int r = kR0; r < kR1; ++r) {
        for (int c = 0; c < kRowsB; ++c) {
          const int expected = ReferenceHamming(&a[r * stride], &b[c * stride], width);
          wrong += dist[(r - kR0) * kRowsB + c] != static_cast<float>(expected);
        }
      }
      EXPECT_EQ(wrong, 0) << "width " << width << ", build " << SimdLevelName(kernel.level)
                          << " (asked " << SimdLevelName(level) << ")";
    }
  }
}

TEST(DescriptorDistance, EverySquaredL2BuildGivesTheExactSum) {
  for (int width : kWidths) {
    const std::size_t stride = width + 5;
    const std::vector<std::uint8_t> a = RandomBytes(kRowsA, stride, 200 + width);
    const std::vector<std::uint8_t> b = RandomBytes(kRowsB, stride, 300 + width);
    const ByteRows ra{a.data(), stride, kRowsA, width}, rb{b.data(), stride, kRowsB, width};
    for (SimdLevel level : SupportedSimdLevels()) {
      const SquaredL2Kernel kernel = ChooseSquaredL2Kernel(level);
      std::vector<float> dist((kR1 - kR0) * kRowsB, -1.0f);
      kernel.rows(ra, kR0, kR1, rb, dist.data());
      int wrong = 0;
      for (int r = kR0; r < kR1; ++r) {
        for (int c = 0; c < kRowsB; ++c) {
          const int expected = ReferenceSquaredL2(&a[r * stride], &b[c * stride], width);
          wrong += dist[(r - kR0) * kRowsB + c] != static_cast<float>(expected);
        }
      }
      EXPECT_EQ(wrong, 0) << "width " << width << ", build " << SimdLevelName(kernel.level);
    }
  }
}

// The extremes: identical rows (0), complementary ones (every bit; 255^2 a byte).
TEST(DescriptorDistance, IdenticalAndOppositeRowsGiveZeroAndTheMaximum) {
  constexpr int kWidth = 61;
  std::vector<std::uint8_t> rows(3 * kWidth, 0);
  for (int k = 0; k < kWidth; ++k) rows[kWidth + k] = rows[k] = static_cast<std::uint8_t>(k * 37);
  for (int k = 0; k < kWidth; ++k) rows[2 * kWidth + k] = static_cast<std::uint8_t>(~rows[k]);
  const PackedBits packed = PackBits(rows.data(), kWidth, 3, kWidth);
  std::vector<std::uint8_t> zeros(kWidth, 0), full(kWidth, 255);
  for (SimdLevel level : SupportedSimdLevels()) {
    float dist[3];
    ChooseHammingKernel(level).rows(packed, 0, 1, packed, dist);
    EXPECT_EQ(dist[0], 0.0f);
    EXPECT_EQ(dist[1], 0.0f);
    EXPECT_EQ(dist[2], 8.0f * kWidth);
    float l2 = -1.0f;
    ChooseSquaredL2Kernel(level).rows({zeros.data(), kWidth, 1, kWidth}, 0, 1,
                                      {full.data(), kWidth, 1, kWidth}, &l2);
    EXPECT_EQ(l2, 255.0f * 255.0f * kWidth);
  }
}

TEST(DescriptorDistance, ALevelTheCpuLacksIsAnError) {
  for (SimdLevel level : {SimdLevel::kAvx2, SimdLevel::kAvx512, SimdLevel::kNeon}) {
    if (CpuSupports(level)) continue;
    EXPECT_THROW(ChooseHammingKernel(level), std::invalid_argument) << SimdLevelName(level);
    EXPECT_THROW(ChooseSquaredL2Kernel(level), std::invalid_argument) << SimdLevelName(level);
  }
}

// kAuto picks the widest build within the process's ceiling (OMNIPOLAR_SIMD).
TEST(DescriptorDistance, AutoPicksTheWidestBuildWithinTheCeiling) {
  const SimdLevel ceiling = SimdCeiling();
  const SimdLevel hamming = ChooseHammingKernel().level;
  EXPECT_TRUE(CpuSupports(hamming));
  if (ceiling == SimdLevel::kBaseline) {
    EXPECT_EQ(hamming, SimdLevel::kBaseline);
  }
  if (ceiling == SimdLevel::kAuto &&
      (CpuSupports(SimdLevel::kAvx2) || CpuSupports(SimdLevel::kNeon))) {
    EXPECT_NE(hamming, SimdLevel::kBaseline);
  }
}

}  // namespace
}  // namespace omnipolar
