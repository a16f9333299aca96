#include "pipeline/feature_matching.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

namespace omnipolar {
namespace {

// Per row i of the distance matrix: the nearest and second nearest column; per column: the
// nearest row. Distances are squared for float descriptors (the ratio is squared to match).
struct Nearest {
  std::vector<int> best_col;
  std::vector<float> best, second;
  std::vector<int> best_row;
};

constexpr int kRowBlock = 64;  // rows of the distance matrix a task computes at once

// Binary descriptors as 64-bit words, zero-padded (the padding adds no distance).
struct PackedBits {
  std::vector<std::uint64_t> words;
  int words_per_row = 0;
};

PackedBits Pack(const cv::Mat& d) {
  PackedBits out;
  out.words_per_row = (d.cols + 7) / 8;
  out.words.assign(static_cast<size_t>(d.rows) * out.words_per_row, 0);
  for (int r = 0; r < d.rows; ++r) {
    std::memcpy(&out.words[static_cast<size_t>(r) * out.words_per_row], d.ptr(r), d.cols);
  }
  return out;
}

// Hamming distances of rows [r0, r1) of a against all rows of b, into dist (row-major). With the
// popcnt instruction the whole scan costs a third of OpenCV 4.6's batchDistance alone at its
// baseline build (AKAZE's 61 bytes, 1200 x 1200, one core: 9 against 25 ns a pair); without it
// (a CPU older than 2008) the same code runs through a bit-trick count.
// Inlined into each caller, so that it is compiled for the caller's instruction set.
[[gnu::always_inline]] inline void HammingRowsImpl(const PackedBits& a, int r0, int r1,
                                                   const PackedBits& b, float* dist) {
  const int w = a.words_per_row;
  const int nb = static_cast<int>(b.words.size() / w);
  for (int r = r0; r < r1; ++r) {
    const std::uint64_t* x = &a.words[static_cast<size_t>(r) * w];
    float* out = dist + static_cast<size_t>(r - r0) * nb;
    for (int c = 0; c < nb; ++c) {
      const std::uint64_t* y = &b.words[static_cast<size_t>(c) * w];
      int bits = 0;
      for (int k = 0; k < w; ++k) bits += __builtin_popcountll(x[k] ^ y[k]);
      out[c] = static_cast<float>(bits);
    }
  }
}

__attribute__((target("popcnt"))) void HammingRowsPopcnt(const PackedBits& a, int r0, int r1,
                                                         const PackedBits& b, float* dist) {
  HammingRowsImpl(a, r0, r1, b, dist);
}

void HammingRows(const PackedBits& a, int r0, int r1, const PackedBits& b, float* dist) {
  static const bool has_popcnt = __builtin_cpu_supports("popcnt");
  if (has_popcnt) {
    HammingRowsPopcnt(a, r0, r1, b, dist);
  } else {
    HammingRowsImpl(a, r0, r1, b, dist);
  }
}

// Squared Euclidean distances of rows [r0, r1) of a against all rows of b (CV_8U vectors, such
// as SIFT's, whose values are whole numbers 0..255), exact in integers. Compiled for AVX2 where
// the CPU has it, the scan takes 0.6x the time of OpenCV 4.6's float batchDistance alone (128
// bytes, 2000 x 2000, one core: 22 against 36 ns a pair).
[[gnu::always_inline]] inline void SquaredL2RowsImpl(const cv::Mat& a, int r0, int r1,
                                                     const cv::Mat& b, float* dist) {
  const int n = a.cols;
  for (int r = r0; r < r1; ++r) {
    const std::uint8_t* x = a.ptr<std::uint8_t>(r);
    float* out = dist + static_cast<size_t>(r - r0) * b.rows;
    for (int c = 0; c < b.rows; ++c) {
      const std::uint8_t* y = b.ptr<std::uint8_t>(c);
      std::int32_t sum = 0;
      for (int k = 0; k < n; ++k) {
        const std::int32_t d = static_cast<std::int16_t>(x[k]) - static_cast<std::int16_t>(y[k]);
        sum += d * d;
      }
      out[c] = static_cast<float>(sum);
    }
  }
}

__attribute__((target("avx2"))) void SquaredL2RowsAvx2(const cv::Mat& a, int r0, int r1,
                                                       const cv::Mat& b, float* dist) {
  SquaredL2RowsImpl(a, r0, r1, b, dist);
}

void SquaredL2Rows(const cv::Mat& a, int r0, int r1, const cv::Mat& b, float* dist) {
  static const bool has_avx2 = __builtin_cpu_supports("avx2");
  if (has_avx2) {
    SquaredL2RowsAvx2(a, r0, r1, b, dist);
  } else {
    SquaredL2RowsImpl(a, r0, r1, b, dist);
  }
}

// Fills dist (rows [r0, r1) x n2, row-major) with the distances of the rows of d1 to those of d2
// (Hamming bits, or squared Euclidean distances).
using BlockDistance = std::function<void(int r0, int r1, float* dist)>;

Nearest Scan(int n1, int n2, const BlockDistance& block_distance) {
  Nearest out;
  out.best_col.assign(n1, -1);
  out.best.assign(n1, std::numeric_limits<float>::infinity());
  out.second.assign(n1, std::numeric_limits<float>::infinity());
  // The column minima are reduced per block, then merged: a block's rows are one task.
  const int blocks = (n1 + kRowBlock - 1) / kRowBlock;
  std::vector<float> block_col_best(static_cast<size_t>(blocks) * n2,
                                    std::numeric_limits<float>::infinity());
  std::vector<int> block_col_row(static_cast<size_t>(blocks) * n2, -1);
  cv::parallel_for_(cv::Range(0, blocks), [&](const cv::Range& range) {
    std::vector<float> dist(static_cast<size_t>(kRowBlock) * n2);
    for (int b = range.start; b < range.end; ++b) {
      const int r0 = b * kRowBlock;
      const int r1 = std::min(n1, r0 + kRowBlock);
      block_distance(r0, r1, dist.data());
      float* col_best = &block_col_best[static_cast<size_t>(b) * n2];
      int* col_row = &block_col_row[static_cast<size_t>(b) * n2];
      for (int r = r0; r < r1; ++r) {
        const float* row = &dist[static_cast<size_t>(r - r0) * n2];
        float best = std::numeric_limits<float>::infinity(), second = best;
        int best_col = -1;
        for (int c = 0; c < n2; ++c) {
          const float d = row[c];
          if (d < best) {
            second = best;
            best = d;
            best_col = c;
          } else if (d < second) {
            second = d;
          }
          if (d < col_best[c]) {
            col_best[c] = d;
            col_row[c] = r;
          }
        }
        out.best_col[r] = best_col;
        out.best[r] = best;
        out.second[r] = second;
      }
    }
  });
  out.best_row.assign(n2, -1);
  for (int c = 0; c < n2; ++c) {
    float best = std::numeric_limits<float>::infinity();
    for (int b = 0; b < blocks; ++b) {
      // Blocks are in row order, so a strict < keeps the first row of a tie, as the row scan does.
      const float d = block_col_best[static_cast<size_t>(b) * n2 + c];
      if (d < best) {
        best = d;
        out.best_row[c] = block_col_row[static_cast<size_t>(b) * n2 + c];
      }
    }
  }
  return out;
}

}  // namespace

std::vector<DescriptorMatch> MutualRatioMatches(const cv::Mat& descriptors1,
                                                const cv::Mat& descriptors2,
                                                DescriptorMetric metric, double ratio) {
  if (!(ratio > 0.0 && ratio <= 1.0)) {
    throw std::invalid_argument("ratio must be in (0, 1], got " + std::to_string(ratio));
  }
  const bool hamming = metric == DescriptorMetric::kHamming;
  if (!hamming && metric != DescriptorMetric::kEuclidean) {
    throw std::invalid_argument("unknown descriptor metric");
  }
  std::vector<DescriptorMatch> matches;
  if (descriptors1.empty() || descriptors2.empty()) return matches;
  if (descriptors1.type() != descriptors2.type() || descriptors1.cols != descriptors2.cols) {
    throw std::invalid_argument("descriptor sets differ in type or width");
  }
  const int type = descriptors1.type();
  if (hamming ? type != CV_8U : (type != CV_8U && type != CV_32F)) {
    throw std::invalid_argument(hamming ? "Hamming distance needs CV_8U descriptors"
                                        : "Euclidean distance needs CV_8U or CV_32F descriptors");
  }
  const int n1 = descriptors1.rows, n2 = descriptors2.rows;
  Nearest nearest;
  if (hamming) {
    const PackedBits a = Pack(descriptors1), b = Pack(descriptors2);
    nearest = Scan(n1, n2, [&](int r0, int r1, float* dist) { HammingRows(a, r0, r1, b, dist); });
  } else if (type == CV_8U) {
    nearest = Scan(n1, n2, [&](int r0, int r1, float* dist) {
      SquaredL2Rows(descriptors1, r0, r1, descriptors2, dist);
    });
  } else {
    nearest = Scan(n1, n2, [&](int r0, int r1, float* dist) {
      cv::Mat out(r1 - r0, n2, CV_32F, dist);
      cv::batchDistance(descriptors1.rowRange(r0, r1), descriptors2, out, CV_32F, cv::noArray(),
                        cv::NORM_L2SQR);
    });
  }
  // The scan holds squared Euclidean distances: square the ratio to match.
  const double ratio_in_scan = hamming ? ratio : ratio * ratio;
  for (int i = 0; i < n1; ++i) {
    const int j = nearest.best_col[i];
    if (j < 0 || nearest.best_row[j] != i) continue;
    if (!(nearest.best[i] < ratio_in_scan * nearest.second[i])) continue;
    const float distance = hamming ? nearest.best[i] : std::sqrt(nearest.best[i]);
    matches.push_back({i, j, distance});
  }
  return matches;
}

}  // namespace omnipolar
