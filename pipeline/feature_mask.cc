#include "pipeline/feature_mask.h"

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace omnipolar {
namespace {

constexpr int kShiftBits = 4;  // fillPoly's fixed point: vertices at 1/16 px
constexpr double kScale = 1 << kShiftBits;
constexpr int kBorderSamples = 360;

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

// Finite rows of `pixels` as fixed-point polygon vertices.
std::vector<cv::Point> Polygon(const RowMatrixX2d& pixels) {
  std::vector<cv::Point> polygon;
  for (Eigen::Index i = 0; i < pixels.rows(); ++i) {
    if (!pixels.row(i).allFinite()) continue;
    polygon.emplace_back(static_cast<int>(std::lround(pixels(i, 0) * kScale)),
                         static_cast<int>(std::lround(pixels(i, 1) * kScale)));
  }
  return polygon;
}

// The pixels of the cone of bearings at half_angle about `axis`.
RowMatrixX2d ConePixels(const Camera& cam, const Eigen::Vector3d& axis, double half_angle) {
  const Eigen::Vector3d p = axis.unitOrthogonal();
  const Eigen::Vector3d q = axis.cross(p);
  RowMatrixX3d directions(kBorderSamples, 3);
  for (int k = 0; k < kBorderSamples; ++k) {
    const double phi = 2.0 * M_PI * k / kBorderSamples;
    directions.row(k) = (std::cos(half_angle) * axis +
                         std::sin(half_angle) * (std::cos(phi) * p + std::sin(phi) * q))
                            .transpose();
  }
  return cam.Project(directions);
}

// Paints the border of `polygon` `value`, margin_px to either side (a thick closed polyline:
// for the outer border an erosion by the margin, for the disc a dilation).
void PaintBorder(cv::Mat& mask, const std::vector<cv::Point>& polygon, double margin_px,
                 int value) {
  const int thickness = static_cast<int>(std::ceil(2.0 * margin_px));
  if (thickness < 1 || polygon.size() < 2) return;
  const std::vector<std::vector<cv::Point>> polygons{polygon};
  cv::polylines(mask, polygons, /*isClosed=*/true, cv::Scalar(value), thickness, cv::LINE_8,
                kShiftBits);
}

}  // namespace

void CheckAnnulusOptions(double reflection_half_angle_rad, double margin_px) {
  Require(std::isfinite(reflection_half_angle_rad) && reflection_half_angle_rad >= 0.0 &&
              reflection_half_angle_rad < M_PI / 2,
          "reflection_half_angle_rad must be in [0, pi/2), got " +
              std::to_string(reflection_half_angle_rad));
  Require(std::isfinite(margin_px) && margin_px >= 0.0 && margin_px <= 1000.0,
          "margin_px must be in [0, 1000], got " + std::to_string(margin_px));
}

cv::Mat AnnulusMask(const Camera& cam, int width, int height, double reflection_half_angle_rad,
                    double margin_px) {
  Require(width >= 1 && width <= 16384 && height >= 1 && height <= 16384,
          "mask size must be in 1..16384, got " + std::to_string(width) + " x " +
              std::to_string(height));
  CheckAnnulusOptions(reflection_half_angle_rad, margin_px);

  cv::Mat mask;
  const std::vector<cv::Point> rim = Polygon(cam.RimPixels(kBorderSamples));
  if (rim.size() >= 3) {
    mask = cv::Mat::zeros(height, width, CV_8U);
    const std::vector<std::vector<cv::Point>> polygons{rim};
    cv::fillPoly(mask, polygons, cv::Scalar(255), cv::LINE_8, kShiftBits);
    PaintBorder(mask, rim, margin_px, 0);
  } else {
    mask = cv::Mat(height, width, CV_8U, cv::Scalar(255));
  }
  // The image frame: its outermost pixels are centred on 0 and width - 1.
  const std::vector<cv::Point> frame{
      {0, 0},
      {static_cast<int>((width - 1) * kScale), 0},
      {static_cast<int>((width - 1) * kScale), static_cast<int>((height - 1) * kScale)},
      {0, static_cast<int>((height - 1) * kScale)}};
  PaintBorder(mask, frame, margin_px, 0);

  if (reflection_half_angle_rad > 0.0) {
    const Eigen::Vector3d axis_h = cam.K() * cam.Rc() * Eigen::Vector3d::UnitZ();
    Eigen::Vector3d axis_bearing;
    if (cam.Bearing(axis_h.head<2>() / axis_h.z(), &axis_bearing)) {
      const std::vector<cv::Point> disc =
          Polygon(ConePixels(cam, axis_bearing, reflection_half_angle_rad));
      if (disc.size() >= 3) {
        const std::vector<std::vector<cv::Point>> polygons{disc};
        cv::fillPoly(mask, polygons, cv::Scalar(0), cv::LINE_8, kShiftBits);
        PaintBorder(mask, disc, margin_px, 0);
      }
    }
  }
  return mask;
}

}  // namespace omnipolar
