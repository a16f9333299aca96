// The calibration pattern of the paper's Fig. 7, as the camera should see it: the mirror rim,
// circles of equal elevation and radial lines of equal azimuth, as pixel polylines computed
// from the camera model (Camera::Project of scene directions), and drawn over a frame. When
// the drawn pattern does not lie on the image's own rim and features, the camera and mirror
// are misplaced (alignment.h estimates by how much).
//
// Directions are in the mirror frame F (z along the mirror axis): elevation e above the plane
// z = 0 and azimuth a from +x towards +y give d = (cos e cos a, cos e sin a, sin e).
#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "calib/alignment_model.h"
#include "geometry/camera.h"

namespace omnipolar {

struct PatternSpec {
  std::vector<double> elevations_deg = {-60, -45, -30, -15, 0, 15, 30};
  std::vector<double> azimuths_deg = {0, 30, 60, 90, 120, 150, 180, 210, 240, 270, 300, 330};
  int samples = 360;   // points per circle / per radial line
  void Check() const;  // throws std::invalid_argument
};

struct PatternPolylines {
  // Each polyline is one connected imaged piece (a curve leaving the mirror is split).
  std::vector<RowMatrixX2d> rim, elevation_circles, azimuth_lines;
  std::vector<double> elevation_of_circle_deg, azimuth_of_line_deg;  // one per polyline
};

PatternPolylines RenderPattern(const Camera& camera, const PatternSpec& spec = {});
// The same pattern as a misplaced (non-central) camera sees it: what the frame shows before
// alignment.
PatternPolylines RenderPattern(const MisplacedCamera& camera, const PatternSpec& spec = {});

// Splits a sampled curve (NaN rows where not imaged) into its imaged pieces of >= 2 points.
std::vector<RowMatrixX2d> SplitAtNaN(const RowMatrixX2d& samples, bool closed);

// `image` (CV_8UC1 or CV_8UC3, taken as RGB) with the pattern drawn over it: rim red,
// elevation circles green, azimuth lines blue (RGB order), anti-aliased, `thickness` px.
cv::Mat DrawPattern(const cv::Mat& image, const PatternPolylines& pattern, int thickness = 1);

}  // namespace omnipolar
