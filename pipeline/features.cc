#include "pipeline/features.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <numeric>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "pipeline/feature_matching.h"

namespace omnipolar {
namespace {

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

struct Features {
  std::vector<cv::Point2d> pixels;  // full-resolution pixels
  cv::Mat descriptors;              // one row per pixel
};

cv::Ptr<cv::Feature2D> MakeDetector(const FeatureOptions& options) {
  if (options.detector == FeatureOptions::Detector::kSift) {
    // SIFT caps its own count (by response) before computing descriptors. Its descriptor values
    // are whole numbers 0..255 (OpenCV rounds them), so CV_8U loses nothing and matches faster.
    return cv::SIFT::create(options.max_features, 3, 0.04, 10, 1.6, CV_8U);
  }
  return cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, /*descriptor_size=*/0,
                           /*descriptor_channels=*/3, static_cast<float>(options.akaze_threshold),
                           /*nOctaves=*/4, options.akaze_octave_layers);
}

// Keypoints (inside `mask`) and their descriptors, on the image reduced by options.downscale.
Features Detect(const cv::Mat& image, const cv::Mat& mask, const FeatureOptions& options) {
  const int s = options.downscale;
  cv::Mat small_image = image, small_mask = mask;
  if (s > 1) {
    const cv::Size size(image.cols / s, image.rows / s);
    cv::resize(image(cv::Rect(0, 0, size.width * s, size.height * s)), small_image, size, 0, 0,
               cv::INTER_AREA);
    // A reduced pixel is kept only when its whole s x s block is.
    cv::resize(mask(cv::Rect(0, 0, size.width * s, size.height * s)), small_mask, size, 0, 0,
               cv::INTER_AREA);
    small_mask = small_mask == 255;
  }
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  MakeDetector(options)->detectAndCompute(small_image, small_mask, keypoints, descriptors);

  // Reduced pixel p covers full-resolution pixels s p .. s p + s - 1: its centre is at
  // s p + (s - 1) / 2 (pixel centres at integers).
  const double offset = 0.5 * (s - 1);
  std::vector<int> order;
  std::vector<cv::Point2d> pixels(keypoints.size());
  for (size_t i = 0; i < keypoints.size(); ++i) {
    pixels[i] = {s * keypoints[i].pt.x + offset, s * keypoints[i].pt.y + offset};
    const int col = static_cast<int>(std::lround(pixels[i].x));
    const int row = static_cast<int>(std::lround(pixels[i].y));
    if (col >= 0 && row >= 0 && col < mask.cols && row < mask.rows &&
        mask.at<std::uint8_t>(row, col) != 0) {
      order.push_back(static_cast<int>(i));
    }
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
  if (static_cast<int>(order.size()) > options.max_features) order.resize(options.max_features);

  Features out;
  out.descriptors.create(static_cast<int>(order.size()), descriptors.cols, descriptors.type());
  for (size_t k = 0; k < order.size(); ++k) {
    out.pixels.push_back(pixels[order[k]]);
    descriptors.row(order[k]).copyTo(out.descriptors.row(static_cast<int>(k)));
  }
  return out;
}

// SIFT gives one keypoint per orientation peak, several at one pixel, and their copies in the
// other image match each other: the same pixel pair would count twice. Keeps, per pixel of either
// image, the match of smallest descriptor distance (then the first), in the input order.
std::vector<DescriptorMatch> OnePerPixel(const std::vector<DescriptorMatch>& matches,
                                         const std::vector<cv::Point2d>& pixels1,
                                         const std::vector<cv::Point2d>& pixels2) {
  std::vector<int> order(matches.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return matches[a].distance < matches[b].distance; });
  const auto key = [](const cv::Point2d& p) { return std::pair(p.x, p.y); };
  std::set<std::pair<double, double>> used1, used2;
  std::vector<char> keep(matches.size(), 0);
  for (int k : order) {
    const auto p1 = key(pixels1[matches[k].index1]);
    const auto p2 = key(pixels2[matches[k].index2]);
    if (used1.count(p1) || used2.count(p2)) continue;
    used1.insert(p1);
    used2.insert(p2);
    keep[k] = 1;
  }
  std::vector<DescriptorMatch> out;
  for (size_t k = 0; k < matches.size(); ++k) {
    if (keep[k]) out.push_back(matches[k]);
  }
  return out;
}

void CheckImage(const cv::Mat& image, const char* name) {
  Require(!image.empty(), std::string(name) + " is empty");
  Require(image.type() == CV_8UC1, std::string(name) + " must be 8-bit single-channel (CV_8UC1)");
}

}  // namespace

void FeatureOptions::Check() const {
  Require(detector == Detector::kAkaze || detector == Detector::kSift, "unknown detector");
  Require(ratio > 0.0 && ratio <= 1.0, "ratio must be in (0, 1], got " + std::to_string(ratio));
  Require(max_features >= 1 && max_features <= 100000,
          "max_features must be in 1..100000, got " + std::to_string(max_features));
  Require(downscale >= 1 && downscale <= 4,
          "downscale must be in 1..4, got " + std::to_string(downscale));
  CheckAnnulusOptions(reflection_half_angle_rad, margin_px);
  Require(std::isfinite(akaze_threshold) && akaze_threshold > 0.0,
          "akaze_threshold must be > 0, got " + std::to_string(akaze_threshold));
  Require(akaze_octave_layers >= 1 && akaze_octave_layers <= 8,
          "akaze_octave_layers must be in 1..8, got " + std::to_string(akaze_octave_layers));
}

Correspondences MatchFeatures(const cv::Mat& image1, const cv::Mat& image2, const Camera& cam1,
                              const Camera& cam2, const FeatureOptions& options) {
  CheckImage(image1, "image1");
  CheckImage(image2, "image2");
  options.Check();

  Features f1, f2;
  std::exception_ptr error2;  // an exception of the worker, rethrown on the caller's thread
  auto detect2 = [&] {
    try {
      const cv::Mat mask2 = AnnulusMask(cam2, image2.cols, image2.rows,
                                        options.reflection_half_angle_rad, options.margin_px);
      f2 = Detect(image2, mask2, options);
    } catch (...) {
      error2 = std::current_exception();
    }
  };
  std::thread worker;
  if (options.parallel_images) worker = std::thread(detect2);
  try {
    const cv::Mat mask1 = AnnulusMask(cam1, image1.cols, image1.rows,
                                      options.reflection_half_angle_rad, options.margin_px);
    f1 = Detect(image1, mask1, options);
  } catch (...) {
    if (worker.joinable()) worker.join();
    throw;
  }
  if (worker.joinable()) {
    worker.join();
  } else {
    detect2();
  }
  if (error2) std::rethrow_exception(error2);

  const std::vector<DescriptorMatch> matches =
      OnePerPixel(MutualRatioMatches(f1.descriptors, f2.descriptors,
                                     options.detector == FeatureOptions::Detector::kSift
                                         ? DescriptorMetric::kEuclidean
                                         : DescriptorMetric::kHamming,
                                     options.ratio),
                  f1.pixels, f2.pixels);
  Correspondences out;
  out.keypoints1 = static_cast<int>(f1.pixels.size());
  out.keypoints2 = static_cast<int>(f2.pixels.size());
  const Eigen::Index n = static_cast<Eigen::Index>(matches.size());
  out.u1.resize(n, 2);
  out.u2.resize(n, 2);
  for (Eigen::Index k = 0; k < n; ++k) {
    const cv::Point2d& p1 = f1.pixels[matches[k].index1];
    const cv::Point2d& p2 = f2.pixels[matches[k].index2];
    out.u1.row(k) << p1.x, p1.y;
    out.u2.row(k) << p2.x, p2.y;
  }
  const RowMatrixX3d x1 = cam1.Bearing(out.u1);
  const RowMatrixX3d x2 = cam2.Bearing(out.u2);
  // Keep the rows that back-project in both images.
  std::vector<Eigen::Index> keep;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (x1.row(k).allFinite() && x2.row(k).allFinite()) keep.push_back(k);
  }
  const Eigen::Index m = static_cast<Eigen::Index>(keep.size());
  RowMatrixX2d u1(m, 2), u2(m, 2);
  out.x1.resize(m, 3);
  out.x2.resize(m, 3);
  out.descriptor_distance.resize(m);
  for (Eigen::Index k = 0; k < m; ++k) {
    u1.row(k) = out.u1.row(keep[k]);
    u2.row(k) = out.u2.row(keep[k]);
    out.x1.row(k) = x1.row(keep[k]);
    out.x2.row(k) = x2.row(keep[k]);
    out.descriptor_distance(k) = matches[keep[k]].distance;
  }
  out.u1 = std::move(u1);
  out.u2 = std::move(u2);
  return out;
}

void SetFeatureThreads(int threads) { cv::setNumThreads(threads > 0 ? threads : -1); }

int FeatureThreads() { return cv::getNumThreads(); }

}  // namespace omnipolar
