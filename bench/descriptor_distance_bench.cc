// Nanoseconds per descriptor pair of the matcher's distance kernels
// (pipeline/descriptor_distance.h), one core, for every build this CPU runs (the portable baseline
// beside the SIMD builds), beside the peer the kernels replace, OpenCV's cv::batchDistance, in the
// same run:
//   - Hamming on AKAZE's 61-byte binary descriptors, 1200 x 1200 (batchDistance NORM_HAMMING);
//   - squared L2 on SIFT's 128 bytes, 2000 x 2000 (batchDistance NORM_L2SQR on the CV_32F copy,
//     the type OpenCV's SIFT gives; the kernels read the bytes).
// Each figure is the best of 5 full scans, ours and the peer's interleaved so that load from
// other processes hits all alike; a scan of all rows is one call, as a matcher task makes them
// (pipeline/feature_matching.cc hands out blocks of rows to threads).
//
//   cmake --build build/<dir> --target descriptor_distance_bench && taskset -c 0
//   build/<dir>/pipeline/descriptor_distance_bench
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/descriptor_distance.h"

namespace {

using omnipolar::SimdLevel;

// Best ns per pair of each scan over 5 rounds, the scans interleaved within a round.
std::vector<double> BestNsPerPair(const std::vector<std::function<void()>>& scans, double pairs) {
  std::vector<double> best(scans.size(), 1e30);
  for (const auto& scan : scans) scan();  // warm-up
  for (int round = 0; round < 5; ++round) {
    for (std::size_t k = 0; k < scans.size(); ++k) {
      const auto start = std::chrono::steady_clock::now();
      scans[k]();
      const std::chrono::duration<double, std::nano> elapsed =
          std::chrono::steady_clock::now() - start;
      best[k] = std::min(best[k], elapsed.count() / pairs);
    }
  }
  return best;
}

}  // namespace

int main() {
  cv::setNumThreads(1);
  cv::RNG rng(1);
  std::printf("descriptor distances, one core (OpenCV %s), ns per pair, best of 5 scans\n",
              CV_VERSION);
  std::printf("%-34s %10s %10s %8s\n", "", "ns/pair", "peer", "peer/ours");

  {  // Hamming, AKAZE
    constexpr int kRows = 1200, kBytes = 61;
    cv::Mat a(kRows, kBytes, CV_8U), b(kRows, kBytes, CV_8U);
    rng.fill(a, cv::RNG::UNIFORM, 0, 256);
    rng.fill(b, cv::RNG::UNIFORM, 0, 256);
    cv::Mat peer_dist;
    const omnipolar::PackedBits pa = omnipolar::PackBits(a.ptr(), a.step[0], kRows, kBytes);
    const omnipolar::PackedBits pb = omnipolar::PackBits(b.ptr(), b.step[0], kRows, kBytes);
    std::vector<float> dist(static_cast<std::size_t>(kRows) * kRows);
    std::vector<std::function<void()>> scans = {
        [&] { cv::batchDistance(a, b, peer_dist, CV_32S, cv::noArray(), cv::NORM_HAMMING); }};
    std::vector<SimdLevel> levels;
    for (SimdLevel level : omnipolar::SupportedSimdLevels()) {
      const omnipolar::HammingKernel kernel = omnipolar::ChooseHammingKernel(level);
      if (kernel.level != level) continue;  // no build of its own at this level
      levels.push_back(level);
      scans.push_back([&, kernel] { kernel.rows(pa, 0, kRows, pb, dist.data()); });
    }
    const std::vector<double> ns = BestNsPerPair(scans, static_cast<double>(kRows) * kRows);
    for (std::size_t k = 0; k < levels.size(); ++k) {
      std::printf("Hamming 61 B, %-20s %10.2f %10.2f %8.2f\n",
                  std::string(omnipolar::SimdLevelName(levels[k])).c_str(), ns[k + 1], ns[0],
                  ns[0] / ns[k + 1]);
    }
    std::printf("  (peer: cv::batchDistance NORM_HAMMING, 1200 x 1200)\n");
  }
  {  // squared L2, SIFT
    constexpr int kRows = 2000, kBytes = 128;
    cv::Mat a(kRows, kBytes, CV_8U), b(kRows, kBytes, CV_8U);
    rng.fill(a, cv::RNG::UNIFORM, 0, 256);
    rng.fill(b, cv::RNG::UNIFORM, 0, 256);
    cv::Mat af, bf, peer_dist;
    a.convertTo(af, CV_32F);
    b.convertTo(bf, CV_32F);
    const omnipolar::ByteRows ra{a.ptr(), a.step[0], kRows, kBytes};
    const omnipolar::ByteRows rb{b.ptr(), b.step[0], kRows, kBytes};
    std::vector<float> dist(static_cast<std::size_t>(kRows) * kRows);
    std::vector<std::function<void()>> scans = {
        [&] { cv::batchDistance(af, bf, peer_dist, CV_32F, cv::noArray(), cv::NORM_L2SQR); }};
    std::vector<SimdLevel> levels;
    for (SimdLevel level : omnipolar::SupportedSimdLevels()) {
      const omnipolar::SquaredL2Kernel kernel = omnipolar::ChooseSquaredL2Kernel(level);
      if (kernel.level != level) continue;
      levels.push_back(level);
      scans.push_back([&, kernel] { kernel.rows(ra, 0, kRows, rb, dist.data()); });
    }
    const std::vector<double> ns = BestNsPerPair(scans, static_cast<double>(kRows) * kRows);
    for (std::size_t k = 0; k < levels.size(); ++k) {
      std::printf("squared L2 128 B, %-17s %10.2f %10.2f %8.2f\n",
                  std::string(omnipolar::SimdLevelName(levels[k])).c_str(), ns[k + 1], ns[0],
                  ns[0] / ns[k + 1]);
    }
    std::printf("  (peer: cv::batchDistance NORM_L2SQR on CV_32F, 2000 x 2000)\n");
  }
  return 0;
}
