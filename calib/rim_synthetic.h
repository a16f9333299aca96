// Synthetic mirror-rim images with known truth, for tests and benchmarks: a bright mirror disc
// (or ellipse) with a blurred rim, vignetting towards it, the camera's dark reflection in the
// middle, wedges of scene texture with edges of their own, glare spots and sensor noise. The
// rim is rendered as out + (in - out) Phi(-d / blur) of the exact signed distance d to the
// curve, so the truth is the curve itself, not a rasterisation of it.
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace omnipolar {

struct RimImageSpec {
  int width = 1024, height = 1024;
  Eigen::Vector2d center{511.5, 511.5};           // px
  double semi_major = 400.0, semi_minor = 400.0;  // px; equal for a circle
  double angle_rad = 0.0;                         // of the major axis
  double blur_px = 1.5;                           // Gaussian sigma of the rim's blur
  double noise_grey = 3.0;                        // sigma of additive Gaussian noise (grey levels)
  double inside_grey = 190.0, outside_grey = 35.0;
  double vignetting = 0.3;            // the mirror's brightness falls by this fraction at the rim
  double reflection_fraction = 0.25;  // radius of the camera's dark reflection / rim radius
  int wedges = 12;                    // scene texture wedges, ending inside 0.92 of the rim
  int glare_spots = 4;                // saturated blobs, some near the rim
  unsigned seed = 1;
};

// CV_8UC1 image of the spec.
cv::Mat RenderRimImage(const RimImageSpec& spec);

}  // namespace omnipolar
