#include "calib/pattern.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace omnipolar {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kFar = 1e6;  // mm: a scene point this far stands for its direction

Eigen::Vector3d Direction(double elevation_deg, double azimuth_deg) {
  const double e = elevation_deg * kDeg, a = azimuth_deg * kDeg;
  return {std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)};
}

void DrawPolylines(cv::Mat* canvas, const std::vector<RowMatrixX2d>& lines, const cv::Scalar& color,
                   int thickness) {
  constexpr int kShift = 4;  // sub-pixel vertices: 1/16 px
  for (const RowMatrixX2d& line : lines) {
    std::vector<cv::Point> pts(line.rows());
    for (Eigen::Index i = 0; i < line.rows(); ++i) {
      pts[i] = {static_cast<int>(std::lround((line(i, 0)) * (1 << kShift))),
                static_cast<int>(std::lround((line(i, 1)) * (1 << kShift)))};
    }
    cv::polylines(*canvas, pts, false, color, thickness, cv::LINE_AA, kShift);
  }
}

}  // namespace

void PatternSpec::Check() const {
  if (samples < 8) throw std::invalid_argument("PatternSpec: samples must be >= 8");
  for (double e : elevations_deg) {
    if (!(e > -90.0 && e < 90.0)) {
      throw std::invalid_argument("PatternSpec: elevations must be in (-90, 90) deg, got " +
                                  std::to_string(e));
    }
  }
  for (double a : azimuths_deg) {
    if (!std::isfinite(a)) throw std::invalid_argument("PatternSpec: azimuths must be finite");
  }
}

std::vector<RowMatrixX2d> SplitAtNaN(const RowMatrixX2d& samples, bool closed) {
  std::vector<RowMatrixX2d> pieces;
  const Eigen::Index n = samples.rows();
  std::vector<Eigen::Vector2d> current;
  auto flush = [&] {
    if (current.size() >= 2) {
      RowMatrixX2d piece(static_cast<Eigen::Index>(current.size()), 2);
      for (size_t i = 0; i < current.size(); ++i) piece.row(i) = current[i].transpose();
      pieces.push_back(std::move(piece));
    }
    current.clear();
  };
  for (Eigen::Index i = 0; i < n; ++i) {
    if (samples.row(i).allFinite()) {
      current.push_back(samples.row(i).transpose());
    } else {
      flush();
    }
  }
  const bool all_imaged = samples.allFinite();
  if (closed && all_imaged && n > 0) current.push_back(samples.row(0).transpose());
  flush();
  // A closed curve cut once: the last piece continues into the first.
  if (closed && !all_imaged && pieces.size() >= 2 && samples.row(0).allFinite() &&
      samples.row(n - 1).allFinite()) {
    RowMatrixX2d joined(pieces.back().rows() + pieces.front().rows(), 2);
    joined << pieces.back(), pieces.front();
    pieces.front() = std::move(joined);
    pieces.pop_back();
  }
  return pieces;
}

namespace {

// `project` maps (N, 3) directions to (N, 2) pixels, NaN rows where not imaged.
template <typename Project>
PatternPolylines RenderWith(const RowMatrixX2d& rim, Project&& project, const PatternSpec& spec) {
  spec.Check();
  PatternPolylines out;
  out.rim = SplitAtNaN(rim, true);
  for (double e : spec.elevations_deg) {
    RowMatrixX3d d(spec.samples, 3);
    for (int k = 0; k < spec.samples; ++k) {
      d.row(k) = Direction(e, 360.0 * k / spec.samples).transpose();
    }
    for (auto& piece : SplitAtNaN(project(d), true)) {
      out.elevation_circles.push_back(std::move(piece));
      out.elevation_of_circle_deg.push_back(e);
    }
  }
  for (double a : spec.azimuths_deg) {
    RowMatrixX3d d(spec.samples, 3);
    for (int k = 0; k < spec.samples; ++k) {
      d.row(k) = Direction(-89.5 + 179.0 * k / (spec.samples - 1), a).transpose();
    }
    for (auto& piece : SplitAtNaN(project(d), false)) {
      out.azimuth_lines.push_back(std::move(piece));
      out.azimuth_of_line_deg.push_back(a);
    }
  }
  return out;
}

}  // namespace

PatternPolylines RenderPattern(const Camera& camera, const PatternSpec& spec) {
  return RenderWith(
      camera.RimPixels(spec.samples),
      [&](const RowMatrixX3d& d) { return camera.Project(RowMatrixX3d(kFar * d)); }, spec);
}

PatternPolylines RenderPattern(const MisplacedCamera& camera, const PatternSpec& spec) {
  return RenderWith(
      camera.RimPixels(spec.samples),
      [&](const RowMatrixX3d& d) {
        RowMatrixX2d px(d.rows(), 2);
        for (Eigen::Index i = 0; i < d.rows(); ++i) {
          Eigen::Vector2d u;
          if (!camera.ProjectDirection(d.row(i).transpose(), &u)) {
            u.setConstant(std::numeric_limits<double>::quiet_NaN());
          }
          px.row(i) = u.transpose();
        }
        return px;
      },
      spec);
}

cv::Mat DrawPattern(const cv::Mat& image, const PatternPolylines& pattern, int thickness) {
  cv::Mat canvas;
  if (image.type() == CV_8UC1) {
    cv::cvtColor(image, canvas, cv::COLOR_GRAY2RGB);
  } else if (image.type() == CV_8UC3) {
    canvas = image.clone();
  } else {
    throw std::invalid_argument("DrawPattern: image must be 8-bit grey or 3-channel");
  }
  if (thickness < 1) throw std::invalid_argument("DrawPattern: thickness must be >= 1");
  DrawPolylines(&canvas, pattern.elevation_circles, cv::Scalar(0, 255, 0), thickness);
  DrawPolylines(&canvas, pattern.azimuth_lines, cv::Scalar(0, 128, 255), thickness);
  DrawPolylines(&canvas, pattern.rim, cv::Scalar(255, 0, 0), thickness);
  return canvas;
}

}  // namespace omnipolar
