// The camera's own reflection: the dark disc round the image of the mirror's axis, found and
// fitted in an image. Its edge is the image of the camera body's outline, which moves with the
// lens's misplacement (calib/alignment_model.h: DiscPixels), so its edge points are an
// observation of the alignment.
//
// 1. Coarse: rays from the guessed centre (inside the disc: the predicted centre is within a
//    fraction of the radius of the real one for any misplacement the alignment handles) take
//    the innermost edge stronger than `min_snr` times the derivative noise of the disc's own
//    flat, dark inside (measured within 0.3 radius of the guess); a RANSAC circle keeps the
//    rays whose first edge was the disc's.
// 2. Fine: rays from that circle's centre take the strongest edge within band_px of it, then
//    RANSAC and the geometric ellipse fit with Huber weights, as the rim fit does.
//
// Failure: nullopt when no disc is found (too few consistent edge points); bad options or image
// type throw std::invalid_argument. Thread-safe; one call uses one thread.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>

#include "calib/rim_circle_fit.h"
#include "calib/rim_ellipse_fit.h"

namespace omnipolar {

struct DiscOptions {
  int num_rays = 180;
  double search_fraction = 0.6;  // the coarse rays search [1 -+ this] x radius_guess
  double band_px = 4.0;          // half-width of the fine search band
  double smoothing_px = 1.0;     // derivative-of-Gaussian sigma along the rays
  int across_px = 1;
  double min_snr = 8.0;
  double min_edge_grey_per_px = 4.0;  // an absolute floor on the coarse edge strength
  double inlier_px = 1.5;
  double huber_px = 0.7;
  double min_inlier_fraction = 0.4;  // of num_rays
  void Check() const;                // throws std::invalid_argument naming the bad option
};

struct DiscFit {
  EllipseFit ellipse;
  CircleFit circle;
  RowMatrixX2d points;  // the inlier sub-pixel edge points (px)
};

// `image`: CV_8UC1 or CV_8UC3 (BGR). center_guess (px) must lie inside the disc; radius_guess
// (px, > 2) its expected radius.
std::optional<DiscFit> FitReflectionDisc(const cv::Mat& image, const Eigen::Vector2d& center_guess,
                                         double radius_guess, const DiscOptions& options = {});

}  // namespace omnipolar
