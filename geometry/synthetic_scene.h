// Synthetic two-view scenes with known ground truth, shared by the C++ tests, the Python tests,
// the demo and the benchmarks.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "geometry/camera.h"
#include "geometry/essential.h"

namespace omnipolar {

struct SceneOptions {
  int num_points = 100;
  double min_distance_mm = 1000.0;  // from camera 1's viewpoint
  double max_distance_mm = 5000.0;
  double noise_px = 0.0;          // standard deviation of Gaussian noise on every pixel
  double outlier_fraction = 0.0;  // share of pairs whose u2 is replaced by a random image point
  std::uint64_t seed = 0;
  // The sensor: pixels outside [0, width) x [0, height) are not observed (0 = no bound; the
  // sphere model, for one, images almost the whole sphere onto an unbounded plane).
  int image_width_px = 0;
  int image_height_px = 0;
  void Check() const;  // throws std::invalid_argument on an impossible option
};

struct SyntheticScene {
  Motion motion;         // X2 = R (X1 - t)
  RowMatrixX3d X1;       // scene points in F1 (mm)
  RowMatrixX2d u1_true;  // exact pixels
  RowMatrixX2d u2_true;
  RowMatrixX2d u1;  // observed pixels: noise added, outliers in u2
  RowMatrixX2d u2;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> inlier;
};

// Points spread uniformly over the directions around camera 1 at distances in
// [min, max], kept when both cameras image them (and their noisy pixels stay on the mirror).
// Throws std::invalid_argument when the cameras share too little of the view to find them.
SyntheticScene MakeSyntheticScene(const Camera& cam1, const Camera& cam2, const Motion& motion,
                                  const SceneOptions& options);

}  // namespace omnipolar
