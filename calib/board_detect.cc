#include "calib/board_detect.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "geometry/check.h"

namespace omnipolar {
namespace {

std::string SizeText(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

// The smallest distance between neighbouring corners along rows and columns (px).
double SmallestSpacing(const std::vector<cv::Point2f>& corners, cv::Size pattern) {
  double smallest = std::numeric_limits<double>::infinity();
  for (int r = 0; r < pattern.height; ++r) {
    for (int c = 0; c < pattern.width; ++c) {
      const int i = r * pattern.width + c;
      if (c + 1 < pattern.width) {
        smallest = std::min(smallest, cv::norm(corners[i] - corners[i + 1]));
      }
      if (r + 1 < pattern.height) {
        smallest = std::min(smallest, cv::norm(corners[i] - corners[i + pattern.width]));
      }
    }
  }
  return smallest;
}

// The search image: the mask's bounding box, with the excluded pixels painted the median grey
// of the included ones (a flat field has no corners and no square edges).
cv::Mat SearchImage(const cv::Mat& grey, const cv::Mat& mask, int margin_px, cv::Rect* roi) {
  if (mask.empty()) {
    *roi = cv::Rect(0, 0, grey.cols, grey.rows);
    return grey;
  }
  const cv::Rect box = cv::boundingRect(mask);
  *roi = cv::Rect(box.x - margin_px, box.y - margin_px, box.width + 2 * margin_px,
                  box.height + 2 * margin_px) &
         cv::Rect(0, 0, grey.cols, grey.rows);
  cv::Mat search = grey(*roi).clone();
  const cv::Mat inside = mask(*roi);
  int histogram[256] = {0};
  int count = 0;
  for (int y = 0; y < search.rows; ++y) {
    for (int x = 0; x < search.cols; ++x) {
      if (inside.at<std::uint8_t>(y, x)) ++histogram[search.at<std::uint8_t>(y, x)], ++count;
    }
  }
  int median = 0;
  for (int seen = 0; median < 255 && (seen += histogram[median]) < count / 2;) ++median;
  search.setTo(cv::Scalar(median), inside == 0);
  return search;
}

bool AllInside(const std::vector<cv::Point2f>& corners, const cv::Mat& mask) {
  if (mask.empty()) return true;
  for (const cv::Point2f& p : corners) {
    const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
    if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows || !mask.at<std::uint8_t>(y, x)) {
      return false;
    }
  }
  return true;
}

}  // namespace

void BoardDetectOptions::Check() const {
  if (!sector_based && !sector_based_exhaustive && !classic) {
    ThrowInvalid("BoardDetectOptions: at least one detector must be enabled");
  }
  if (!(subpix_window_fraction > 0.0 && subpix_window_fraction <= 0.5)) {
    ThrowInvalid("subpix_window_fraction must be in (0, 0.5], got " +
                 std::to_string(subpix_window_fraction));
  }
  if (max_subpix_half_window_px < 2 || max_subpix_half_window_px > 50) {
    ThrowInvalid("max_subpix_half_window_px must be in [2, 50], got " +
                 std::to_string(max_subpix_half_window_px));
  }
  if (mask_margin_px < 0 || mask_margin_px > 1000) {
    ThrowInvalid("mask_margin_px must be in [0, 1000], got " + std::to_string(mask_margin_px));
  }
}

BoardCorners DetectBoardCorners(const cv::Mat& image, cv::Size pattern_size, const cv::Mat& mask,
                                const BoardDetectOptions& options) {
  options.Check();
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_8UC3)) {
    ThrowInvalid("image must be a non-empty 8-bit grey or BGR image, got type " +
                 std::to_string(image.type()) + " of " + SizeText(image.size()));
  }
  if (pattern_size.width < 3 || pattern_size.height < 3) {
    ThrowInvalid("pattern_size must be at least 3x3 inner corners (cols x rows), got " +
                 SizeText(pattern_size));
  }
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image.size())) {
    ThrowInvalid("mask must be 8-bit grey of the image's size " + SizeText(image.size()) +
                 ", got type " + std::to_string(mask.type()) + " of " + SizeText(mask.size()));
  }
  cv::Mat grey = image;
  if (image.type() == CV_8UC3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);

  BoardCorners result;
  if (!mask.empty() && cv::countNonZero(mask) == 0) {
    result.reason = "the mask excludes the whole image";
    return result;
  }
  cv::Rect roi;
  const cv::Mat search = SearchImage(grey, mask, options.mask_margin_px, &roi);

  std::vector<cv::Point2f> corners;
  bool found = false, outside_mask = false;
  const auto accept = [&](const char* method) {
    const cv::Point2f offset(static_cast<float>(roi.x), static_cast<float>(roi.y));
    for (cv::Point2f& p : corners) p += offset;
    if (!AllInside(corners, mask)) {
      outside_mask = true;
      return false;
    }
    result.method = method;
    return true;
  };
  if (options.sector_based) {
    found =
        cv::findChessboardCornersSB(search, pattern_size, corners, cv::CALIB_CB_NORMALIZE_IMAGE) &&
        accept("sector-based");
  }
  if (!found && options.sector_based_exhaustive) {
    found = cv::findChessboardCornersSB(
                search, pattern_size, corners,
                cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY) &&
            accept("sector-based exhaustive");
  }
  if (!found && options.classic) {
    found =
        cv::findChessboardCorners(search, pattern_size, corners,
                                  cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE) &&
        accept("classic");
  }
  if (!found) {
    result.reason = outside_mask ? "a board of " + SizeText(pattern_size) +
                                       " inner corners was found but reaches outside the mask"
                                 : "no board of " + SizeText(pattern_size) +
                                       " inner corners (cols x rows) found";
    return result;
  }
  // The classic quads' corners are only pixel-accurate and the plain sector-based fit leaves
  // ~0.2 px (rendered boards, board_detect_test.cc): refine each as the saddle point of its
  // window, on the image itself (not the painted search image: a window may reach past the
  // mask into real pixels). The exhaustive search ran with CALIB_CB_ACCURACY, its own finer
  // fit; cornerSubPix after it made the Mei set's overexposed img_para_002 worse (0.37 -> 0.93
  // px RMS after calibration), so its corners are kept.
  if (options.refine_subpix && result.method != "sector-based exhaustive") {
    const double spacing = SmallestSpacing(corners, pattern_size);
    const int half = std::clamp(static_cast<int>(options.subpix_window_fraction * spacing), 2,
                                options.max_subpix_half_window_px);
    cv::cornerSubPix(grey, corners, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.01));
  }
  result.found = true;
  result.corners_px.resize(static_cast<Eigen::Index>(corners.size()), 2);
  for (size_t i = 0; i < corners.size(); ++i) {
    result.corners_px(static_cast<Eigen::Index>(i), 0) = corners[i].x;
    result.corners_px(static_cast<Eigen::Index>(i), 1) = corners[i].y;
  }
  return result;
}

}  // namespace omnipolar
