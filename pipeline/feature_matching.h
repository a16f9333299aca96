// Matching of two descriptor sets by mutual nearest neighbours with Lowe's ratio test: i in set
// 1 and j in set 2 match when j is i's nearest neighbour, i is j's, and i's nearest is closer
// than `ratio` times its second nearest. Brute force over the full distance matrix, computed
// once and read both ways (two k-nearest searches would compute it twice).
#pragma once

#include <opencv2/core/mat.hpp>
#include <vector>

namespace omnipolar {

enum class DescriptorMetric {
  kHamming,    // CV_8U rows are bit strings (AKAZE's MLDB, ORB)
  kEuclidean,  // CV_8U or CV_32F rows are vectors (SIFT)
};

struct DescriptorMatch {
  int index1;
  int index2;
  float distance;  // Hamming bits, or Euclidean distance
};

// descriptors: one row each, compared by `metric`. ratio in (0, 1]: 1 keeps every mutual
// nearest pair whose nearest is strictly closer than its second (ties, which the ratio cannot
// tell apart, are dropped). Sorted by index1; no index appears twice. Runs on OpenCV's thread
// pool. Throws std::invalid_argument for mismatched types or widths, a type the metric does not
// take, or ratio out of range.
std::vector<DescriptorMatch> MutualRatioMatches(const cv::Mat& descriptors1,
                                                const cv::Mat& descriptors2,
                                                DescriptorMetric metric, double ratio);

}  // namespace omnipolar
