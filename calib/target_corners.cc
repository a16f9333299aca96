#include "calib/target_corners.h"

#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace omnipolar {

RowMatrixX2d RefineCorners(const cv::Mat& image, const RowMatrixX2d& predicted, int half_window_px,
                           double max_shift_px) {
  if (half_window_px < 2 || half_window_px > 20) {
    throw std::invalid_argument("RefineCorners: half_window_px must be in [2, 20], got " +
                                std::to_string(half_window_px));
  }
  cv::Mat gray;
  if (image.type() == CV_8UC1) {
    gray = image;
  } else if (image.type() == CV_8UC3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else {
    throw std::invalid_argument("RefineCorners: image must be 8-bit grey or 3-channel");
  }
  RowMatrixX2d out(predicted.rows(), 2);
  out.setConstant(std::numeric_limits<double>::quiet_NaN());
  std::vector<cv::Point2f> points;
  std::vector<Eigen::Index> rows;
  const double margin = half_window_px + 2.0;
  for (Eigen::Index i = 0; i < predicted.rows(); ++i) {
    const double u = predicted(i, 0), v = predicted(i, 1);
    if (!std::isfinite(u) || !std::isfinite(v) || u < margin || v < margin ||
        u > gray.cols - 1 - margin || v > gray.rows - 1 - margin) {
      continue;
    }
    points.emplace_back(static_cast<float>(u), static_cast<float>(v));
    rows.push_back(i);
  }
  if (points.empty()) return out;
  cv::cornerSubPix(gray, points, cv::Size(half_window_px, half_window_px), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 1e-4));
  for (size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector2d p(points[k].x, points[k].y);
    if ((p - predicted.row(rows[k]).transpose()).norm() <= max_shift_px) {
      out.row(rows[k]) = p.transpose();
    }
  }
  return out;
}

}  // namespace omnipolar
