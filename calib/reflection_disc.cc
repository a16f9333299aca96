#include "calib/reflection_disc.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "calib/rim_edges.h"

namespace omnipolar {
namespace {

constexpr int kRansacIterations = 200;
constexpr double kCoarseInlierPx = 2.0;
constexpr double kInteriorFraction = 0.3;

cv::Mat ToGray(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  if (image.type() == CV_8UC3) {
    cv::Mat gray;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    return gray;
  }
  throw std::invalid_argument(
      "FitReflectionDisc: image must be 8-bit grey or 3-channel, got "
      "OpenCV type " +
      std::to_string(image.type()));
}

// The smoothed derivative's noise inside the disc: the grey std of its flat inside times the
// gain of a unit derivative-of-Gaussian on white noise, 1 / (2 sqrt(pi) sigma^3)^(1/2).
double InteriorDerivativeNoise(const cv::Mat& gray, const Eigen::Vector2d& c, double radius,
                               double smoothing_px) {
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  const int r = std::max(2, static_cast<int>(radius));
  for (int v = static_cast<int>(c.y()) - r; v <= static_cast<int>(c.y()) + r; ++v) {
    for (int u = static_cast<int>(c.x()) - r; u <= static_cast<int>(c.x()) + r; ++u) {
      if (u < 0 || v < 0 || u >= gray.cols || v >= gray.rows) continue;
      if ((u - c.x()) * (u - c.x()) + (v - c.y()) * (v - c.y()) > radius * radius) continue;
      const double g = gray.at<std::uint8_t>(v, u);
      sum += g, sum2 += g * g, ++n;
    }
  }
  if (n < 10) return 0.0;
  const double sd = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
  return sd / std::sqrt(2.0 * std::sqrt(M_PI) * std::pow(smoothing_px, 3));
}

RowMatrixX2d EdgePoints(const cv::Mat& gray, const Eigen::Vector2d& origin, int rays, double r_min,
                        double r_max, const RayEdgeOptions& ray) {
  RowMatrixX2d points(rays, 2);
  int count = 0;
  for (int i = 0; i < rays; ++i) {
    const double angle = 2.0 * M_PI * (i + 0.5) / rays;
    const Eigen::Vector2d dir(std::cos(angle), std::sin(angle));
    const auto edge = EdgeAlongRay(gray, origin, dir, r_min, r_max, ray);
    if (!edge || edge->clipped) continue;
    points.row(count++) = (origin + edge->radius * dir).transpose();
  }
  points.conservativeResize(count, 2);
  return points;
}

RowMatrixX2d Select(const RowMatrixX2d& points, const std::vector<char>& mask) {
  RowMatrixX2d out(std::count(mask.begin(), mask.end(), 1), 2);
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (mask[i]) out.row(k++) = points.row(i);
  }
  return out;
}

}  // namespace

void DiscOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("DiscOptions: " + what); };
  if (num_rays < 12) fail("num_rays must be >= 12, got " + std::to_string(num_rays));
  if (!(search_fraction > 0.0 && search_fraction < 1.0)) {
    fail("search_fraction must be in (0, 1), got " + std::to_string(search_fraction));
  }
  if (!(band_px >= 2.0)) fail("band_px must be >= 2, got " + std::to_string(band_px));
  if (!(smoothing_px >= 0.5 && smoothing_px <= 10.0)) {
    fail("smoothing_px must be in [0.5, 10], got " + std::to_string(smoothing_px));
  }
  if (across_px < 0 || across_px > 10) fail("across_px must be in [0, 10]");
  if (!(min_snr >= 0.0)) fail("min_snr must be >= 0");
  if (!(inlier_px > 0.0)) fail("inlier_px must be > 0");
  if (!(min_inlier_fraction > 0.0 && min_inlier_fraction <= 1.0)) {
    fail("min_inlier_fraction must be in (0, 1]");
  }
}

std::optional<DiscFit> FitReflectionDisc(const cv::Mat& image, const Eigen::Vector2d& center_guess,
                                         double radius_guess, const DiscOptions& options) {
  options.Check();
  if (!center_guess.allFinite() || !(radius_guess > 2.0)) {
    throw std::invalid_argument(
        "FitReflectionDisc: needs a finite centre guess and a radius "
        "guess > 2 px");
  }
  const cv::Mat gray = ToGray(image);
  const int min_inliers =
      std::max(12, static_cast<int>(std::ceil(options.min_inlier_fraction * options.num_rays)));

  // 1. The first edge out of the flat inside, on each ray.
  RayEdgeOptions coarse_ray;
  coarse_ray.pick = EdgePick::kInnermost;
  coarse_ray.smoothing_px = options.smoothing_px;
  coarse_ray.across_half_width = options.across_px;
  coarse_ray.min_strength =
      std::max(options.min_edge_grey_per_px,
               options.min_snr * InteriorDerivativeNoise(gray, center_guess,
                                                         kInteriorFraction * radius_guess,
                                                         options.smoothing_px));
  const double r_lo = (1.0 - options.search_fraction) * radius_guess;
  const double r_hi = (1.0 + options.search_fraction) * radius_guess;
  const RowMatrixX2d coarse_points =
      EdgePoints(gray, center_guess, options.num_rays, r_lo, r_hi, coarse_ray);
  if (coarse_points.rows() < min_inliers) return std::nullopt;
  std::vector<char> mask;
  const auto coarse = RansacCircle(coarse_points, kCoarseInlierPx, r_lo, r_hi + radius_guess,
                                   kRansacIterations, 1u, &mask);
  if (!coarse || std::count(mask.begin(), mask.end(), 1) < min_inliers) return std::nullopt;

  // 2. The strongest edge near that circle, from its centre.
  RayEdgeOptions fine_ray;
  fine_ray.pick = EdgePick::kStrongest;
  fine_ray.smoothing_px = options.smoothing_px;
  fine_ray.across_half_width = options.across_px;
  fine_ray.min_strength = coarse_ray.min_strength;
  const RowMatrixX2d points =
      EdgePoints(gray, coarse->center, options.num_rays, coarse->radius - options.band_px,
                 coarse->radius + options.band_px, fine_ray);
  if (points.rows() < min_inliers) return std::nullopt;
  const auto seed = RansacCircle(points, options.inlier_px, r_lo, r_hi + radius_guess,
                                 kRansacIterations, 2u, &mask);
  if (!seed) return std::nullopt;
  RowMatrixX2d inliers = Select(points, mask);
  if (inliers.rows() < min_inliers) return std::nullopt;
  auto circle = GeometricCircleFit(inliers, *seed, options.huber_px);
  if (!circle) return std::nullopt;
  std::optional<EllipseFit> ellipse;
  for (int round = 0; round < 3; ++round) {
    ellipse = GeometricEllipseFit(inliers, circle->circle, options.huber_px);
    if (!ellipse) return std::nullopt;
    const Ellipse& e = ellipse->ellipse;
    const Eigen::Matrix2d R = Eigen::Rotation2Dd(e.angle_rad).toRotationMatrix();
    const Eigen::Matrix2d S =
        R * Eigen::Vector2d(e.semi_major, e.semi_minor).asDiagonal() * R.transpose();
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      double t;
      mask[i] =
          std::abs(EllipseDistance(e.center, S, points.row(i).transpose(), &t)) < options.inlier_px;
    }
    inliers = Select(points, mask);
    if (inliers.rows() < min_inliers) return std::nullopt;
  }
  ellipse = GeometricEllipseFit(inliers, circle->circle, options.huber_px);
  circle = GeometricCircleFit(inliers, circle->circle, options.huber_px);
  if (!ellipse || !circle) return std::nullopt;
  return DiscFit{*ellipse, *circle, inliers};
}

}  // namespace omnipolar
