#include "pipeline/feature_matching.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

#include "pipeline/descriptor_distance.h"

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

PackedBits Pack(const cv::Mat& d) { return PackBits(d.ptr(), d.step[0], d.rows, d.cols); }

ByteRows Rows(const cv::Mat& d) {
  return ByteRows{d.ptr<std::uint8_t>(), d.step[0], d.rows, d.cols};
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
  // The kernels are chosen here, on the caller's thread: a bad OMNIPOLAR_SIMD throws to it.
  if (hamming) {
    const HammingRowsFn rows = ChooseHammingKernel().rows;
    const PackedBits a = Pack(descriptors1), b = Pack(descriptors2);
    nearest = Scan(n1, n2, [&](int r0, int r1, float* dist) { rows(a, r0, r1, b, dist); });
  } else if (type == CV_8U) {
    const SquaredL2RowsFn rows = ChooseSquaredL2Kernel().rows;
    const ByteRows a = Rows(descriptors1), b = Rows(descriptors2);
    nearest = Scan(n1, n2, [&](int r0, int r1, float* dist) { rows(a, r0, r1, b, dist); });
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
