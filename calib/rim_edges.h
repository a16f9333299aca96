// Sub-pixel edges along rays: the grey profile is sampled (bilinear, 1 sample per px) along a
// ray, differentiated with a derivative-of-Gaussian, and an edge is a local maximum of the
// absolute derivative, located to sub-pixel by a parabola through its three samples. Rays are
// cut at the image border, so a rim cut off by the border simply yields no edge there.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <vector>

namespace omnipolar {

enum class EdgePick {
  kOutermost,  // the outermost edge at least `relative_strength` of the ray's strongest
  kStrongest,  // the strongest edge in the window
  kInnermost,  // the innermost edge above `min_strength` (the camera's reflection: from its
               // flat dark inside, the first edge out is its own)
};

struct RayEdgeOptions {
  double smoothing_px = 1.0;       // sigma of the derivative-of-Gaussian along the ray
  double min_strength = 0.0;       // absolute floor on |derivative| (grey levels / px)
  double relative_strength = 0.3;  // kOutermost: fraction of the ray's strongest edge
  EdgePick pick = EdgePick::kOutermost;
  // Each profile sample averages 2 w + 1 samples 1 px apart across the ray (w = this): noise
  // falls by sqrt(2 w + 1) while a rim of radius R >> w bends by only w^2 / 2R across them.
  int across_half_width = 0;
};

struct RayEdge {
  double radius = 0.0;    // distance from the ray origin to the edge (px)
  double strength = 0.0;  // |derivative| at the edge (grey levels / px)
  bool clipped = false;   // the window was cut short by the image border
};

// The edge on the ray origin + r dir (dir a unit vector) for r in [r_min, r_max], or nullopt
// when there is none above the thresholds or the window lies outside the image. `gray` is
// CV_8UC1. When `derivatives` is given, the window's |derivative| samples are appended to it
// (used to estimate the noise level).
std::optional<RayEdge> EdgeAlongRay(const cv::Mat& gray, const Eigen::Vector2d& origin,
                                    const Eigen::Vector2d& dir, double r_min, double r_max,
                                    const RayEdgeOptions& options,
                                    std::vector<float>* derivatives = nullptr);

}  // namespace omnipolar
