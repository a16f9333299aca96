#include "calib/rim_fit.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "calib/rim_edges.h"

namespace omnipolar {
namespace {

constexpr int kCoarseRays = 180;
constexpr int kRansacIterations = 300;
constexpr double kCoarseInlierPx = 1.5;  // coarse pixels: edges there are good to ~0.3 px

cv::Mat ToGray(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  if (image.type() == CV_8UC3) {
    cv::Mat gray;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    return gray;
  }
  throw std::invalid_argument("FitRim: image must be 8-bit grey or 3-channel, got OpenCV type " +
                              std::to_string(image.type()));
}

// The robust noise level of the absolute derivative samples: most samples lie on flat image
// parts, so their median absolute value is the noise (1.4826 turns a MAD into a sigma).
double NoiseLevel(std::vector<float>& derivatives) {
  if (derivatives.empty()) return 0.0;
  auto mid = derivatives.begin() + derivatives.size() / 2;
  std::nth_element(derivatives.begin(), mid, derivatives.end());
  return 1.4826 * *mid;
}

struct EdgeSet {
  RowMatrixX2d points;
  int count = 0;
};

// Points of one edge per ray; edges weaker than min_snr noise levels are dropped.
EdgeSet EdgesOnRays(const cv::Mat& gray, const Eigen::Vector2d& origin, int rays, double r_min,
                    double r_max, const RayEdgeOptions& ray_options, bool reject_clipped,
                    double min_snr) {
  std::vector<float> derivatives;
  std::vector<std::pair<Eigen::Vector2d, double>> found;
  found.reserve(rays);
  for (int i = 0; i < rays; ++i) {
    const double angle = 2.0 * M_PI * (i + 0.5) / rays;
    const Eigen::Vector2d dir(std::cos(angle), std::sin(angle));
    const auto edge = EdgeAlongRay(gray, origin, dir, r_min, r_max, ray_options, &derivatives);
    if (!edge || (reject_clipped && edge->clipped)) continue;
    found.emplace_back(origin + edge->radius * dir, edge->strength);
  }
  const double threshold = min_snr * NoiseLevel(derivatives);
  EdgeSet set;
  set.points.resize(static_cast<Eigen::Index>(found.size()), 2);
  for (const auto& [p, strength] : found) {
    if (strength < threshold) continue;
    set.points.row(set.count++) = p.transpose();
  }
  set.points.conservativeResize(set.count, 2);
  return set;
}

RowMatrixX2d Select(const RowMatrixX2d& points, const std::vector<char>& mask) {
  RowMatrixX2d out(std::count(mask.begin(), mask.end(), 1), 2);
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (mask[i]) out.row(k++) = points.row(i);
  }
  return out;
}

// RANSAC then the geometric fit of its inliers.
std::optional<CircleFit> RobustCircle(const RowMatrixX2d& points, double inlier_px, double huber_px,
                                      double min_radius, double max_radius,
                                      std::vector<char>* mask) {
  const auto seed_circle =
      RansacCircle(points, inlier_px, min_radius, max_radius, kRansacIterations, 1u, mask);
  if (!seed_circle) return std::nullopt;
  const RowMatrixX2d inliers = Select(points, *mask);
  return GeometricCircleFit(inliers, *seed_circle, huber_px);
}

std::optional<Circle> CoarseRim(const cv::Mat& gray, const Eigen::Vector2d& start,
                                const RimOptions& options, double min_radius, double max_radius) {
  const double scale =
      std::max(1.0, static_cast<double>(std::max(gray.cols, gray.rows)) / options.coarse_size);
  cv::Mat small = gray;
  if (scale > 1.0) {
    cv::resize(gray, small,
               cv::Size(static_cast<int>(std::lround(gray.cols / scale)),
                        static_cast<int>(std::lround(gray.rows / scale))),
               0, 0, cv::INTER_AREA);
  }
  const double sx = static_cast<double>(gray.cols) / small.cols;
  const double sy = static_cast<double>(gray.rows) / small.rows;
  // Pixel centres: u_small = (u + 0.5) / s - 0.5.
  const Eigen::Vector2d origin((start.x() + 0.5) / sx - 0.5, (start.y() + 0.5) / sy - 0.5);
  RayEdgeOptions ray;
  ray.pick = EdgePick::kOutermost;
  const double r_max = std::hypot(small.cols, small.rows);
  EdgeSet edges = EdgesOnRays(small, origin, kCoarseRays, 3.0, r_max, ray, false, options.min_snr);
  for (Eigen::Index i = 0; i < edges.count; ++i) {
    edges.points(i, 0) = (edges.points(i, 0) + 0.5) * sx - 0.5;
    edges.points(i, 1) = (edges.points(i, 1) + 0.5) * sy - 0.5;
  }
  std::vector<char> mask;
  const double threshold = kCoarseInlierPx * std::max(sx, sy) * (options.fit_ellipse ? 2.0 : 1.0);
  const auto fit =
      RobustCircle(edges.points, threshold, threshold / 2.0, min_radius, max_radius, &mask);
  if (!fit || std::count(mask.begin(), mask.end(), 1) < 12) return std::nullopt;
  return fit->circle;
}

}  // namespace

void RimOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("RimOptions: " + what); };
  if (num_rays < 12) fail("num_rays must be >= 12, got " + std::to_string(num_rays));
  if (coarse_size < 64) fail("coarse_size must be >= 64, got " + std::to_string(coarse_size));
  if (!(band_px >= 3.0)) fail("band_px must be >= 3, got " + std::to_string(band_px));
  if (!(smoothing_px >= 0.5 && smoothing_px <= 10.0)) {
    fail("smoothing_px must be in [0.5, 10], got " + std::to_string(smoothing_px));
  }
  if (!(min_radius_fraction > 0.0 && min_radius_fraction < 1.0)) {
    fail("min_radius_fraction must be in (0, 1), got " + std::to_string(min_radius_fraction));
  }
  if (across_px < 0 || across_px > 10) {
    fail("across_px must be in [0, 10], got " + std::to_string(across_px));
  }
  if (!(min_snr >= 0.0)) fail("min_snr must be >= 0, got " + std::to_string(min_snr));
  if (!(inlier_px > 0.0)) fail("inlier_px must be > 0, got " + std::to_string(inlier_px));
  if (!(huber_px >= 0.0)) fail("huber_px must be >= 0, got " + std::to_string(huber_px));
  if (!(min_inlier_fraction > 0.0 && min_inlier_fraction <= 1.0)) {
    fail("min_inlier_fraction must be in (0, 1], got " + std::to_string(min_inlier_fraction));
  }
  if (radius_guess && !center_guess) fail("radius_guess needs center_guess");
  if (radius_guess && !(*radius_guess > 0.0)) {
    fail("radius_guess must be > 0, got " + std::to_string(*radius_guess));
  }
  if (center_guess && !center_guess->allFinite()) fail("center_guess must be finite");
}

std::optional<RimFit> FitRim(const cv::Mat& image, const RimOptions& options) {
  options.Check();
  const cv::Mat gray = ToGray(image);
  if (gray.cols < 32 || gray.rows < 32) {
    throw std::invalid_argument("FitRim: image must be at least 32x32, got " +
                                std::to_string(gray.cols) + "x" + std::to_string(gray.rows));
  }
  const double min_radius = options.min_radius_fraction * std::min(gray.cols, gray.rows);
  const double max_radius = std::hypot(gray.cols, gray.rows);
  Circle coarse;
  if (options.radius_guess) {
    coarse = {*options.center_guess, *options.radius_guess};
  } else {
    const Eigen::Vector2d start = options.center_guess.value_or(
        Eigen::Vector2d((gray.cols - 1) / 2.0, (gray.rows - 1) / 2.0));
    const auto c = CoarseRim(gray, start, options, min_radius, max_radius);
    if (!c) return std::nullopt;
    coarse = *c;
  }

  RayEdgeOptions ray;
  ray.pick = EdgePick::kStrongest;
  ray.smoothing_px = options.smoothing_px;
  ray.across_half_width = options.across_px;
  const EdgeSet edges =
      EdgesOnRays(gray, coarse.center, options.num_rays, coarse.radius - options.band_px,
                  coarse.radius + options.band_px, ray, true, options.min_snr);
  const int min_inliers =
      std::max(12, static_cast<int>(std::ceil(options.min_inlier_fraction * options.num_rays)));
  if (edges.count < min_inliers) return std::nullopt;
  // A tilted camera's rim departs from a circle: the circle stage then only seeds the points,
  // and the ellipse gathers the rest over a few rounds of fit and reselection.
  const double gather_px = options.fit_ellipse ? 2.0 * options.inlier_px : options.inlier_px;
  std::vector<char> mask;
  auto circle =
      RobustCircle(edges.points, gather_px, options.huber_px, min_radius, max_radius, &mask);
  if (!circle) return std::nullopt;
  RimFit rim;
  rim.rays_with_edge = edges.count;
  RowMatrixX2d inliers = Select(edges.points, mask);
  if (options.fit_ellipse) {
    for (int round = 0; round < 4; ++round) {
      if (inliers.rows() < min_inliers) return std::nullopt;
      rim.ellipse = GeometricEllipseFit(inliers, circle->circle, options.huber_px);
      if (!rim.ellipse) return std::nullopt;
      const Ellipse& e = rim.ellipse->ellipse;
      const Eigen::Matrix2d R = Eigen::Rotation2Dd(e.angle_rad).toRotationMatrix();
      const Eigen::Matrix2d S =
          R * Eigen::Vector2d(e.semi_major, e.semi_minor).asDiagonal() * R.transpose();
      for (Eigen::Index i = 0; i < edges.points.rows(); ++i) {
        double t;
        mask[i] = std::abs(EllipseDistance(e.center, S, edges.points.row(i).transpose(), &t)) <
                  options.inlier_px;
      }
      inliers = Select(edges.points, mask);
    }
    if (inliers.rows() < min_inliers) return std::nullopt;
    rim.ellipse = GeometricEllipseFit(inliers, circle->circle, options.huber_px);
    if (!rim.ellipse) return std::nullopt;
  }
  if (inliers.rows() < min_inliers) return std::nullopt;
  circle = GeometricCircleFit(inliers, circle->circle, options.huber_px);
  if (!circle) return std::nullopt;
  rim.circle = *circle;
  rim.points = std::move(inliers);
  return rim;
}

}  // namespace omnipolar
