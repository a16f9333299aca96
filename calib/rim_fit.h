// The mirror rim: the boundary of the bright mirror disc, found and fitted in an image.
//
// 1. Coarse: on a copy downscaled to ~`coarse_size` px, rays from the start point (the guess,
//    else the image centre) take the outermost strong edge each, so that the camera's own
//    reflection and glare inside the mirror are passed over; a RANSAC circle rejects rays that
//    left the image before the rim or met an edge outside it.
// 2. Fine: at full resolution, `num_rays` rays from the coarse centre take the strongest edge in
//    a narrow band about the coarse circle; rays whose band leaves the image give no point (a
//    rim cut by the border leaves partial arcs). RANSAC again, then the geometric circle fit
//    (and on request the geometric ellipse fit, for a tilted camera) with Huber weights.
// The covariance comes from the residuals, so it says how well the edge points agree with a
// circle; it does not know about a bias common to all of them (e.g. a soft rim).
//
// Failure: nullopt when no rim is found (too few consistent edge points); bad options or image
// type throw std::invalid_argument. Thread-safe (no shared state); one call uses one thread.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <vector>

#include "calib/rim_circle_fit.h"
#include "calib/rim_ellipse_fit.h"

namespace omnipolar {

struct RimOptions {
  bool fit_ellipse = false;
  std::optional<Eigen::Vector2d> center_guess;  // px; default: the image centre
  // px; with center_guess, skips the coarse stage (the guess must be within band_px).
  std::optional<double> radius_guess;
  int num_rays = 360;         // fine-stage rays, evenly spread in angle
  int coarse_size = 256;      // px, the longer side of the coarse image
  double band_px = 12.0;      // half-width of the fine search band about the coarse circle
  double smoothing_px = 1.5;  // derivative-of-Gaussian sigma along the rays (full resolution)
  int across_px = 2;          // each fine-ray sample averages 2 across_px + 1 px across the ray
  double min_radius_fraction = 0.1;  // of the shorter image side: smaller circles are refused
  // An edge must be this many times the noise level of the derivative (estimated from the
  // coarse rays by the median absolute deviation) to count.
  double min_snr = 4.0;
  double inlier_px = 2.0;             // RANSAC threshold at full resolution
  double huber_px = 1.0;              // Huber scale of the final fit
  double min_inlier_fraction = 0.15;  // of num_rays: fewer inliers means no rim found
  void Check() const;                 // throws std::invalid_argument naming the bad option
};

struct RimFit {
  CircleFit circle;
  std::optional<EllipseFit> ellipse;  // when options.fit_ellipse
  RowMatrixX2d points;                // the inlier edge points (px)
  int rays_with_edge = 0;             // fine rays that gave an edge point (inliers or not)
};

// `image`: CV_8UC1, or CV_8UC3 (converted as BGR, OpenCV's order).
std::optional<RimFit> FitRim(const cv::Mat& image, const RimOptions& options = {});

}  // namespace omnipolar
