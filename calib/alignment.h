// Alignment of the camera to the mirror (the paper's Fig. 7, automated): estimates with Ceres
// the misplacement of the camera (its centre's offset from F', mm, and its tilt about x and y)
// from the fitted rim ellipse and, when available, pixels of scene features at known
// directions (e.g. a calibration target round the mirror whose elevations and azimuths are
// known). K and the mirror are held at their calibrated values.
//
// What is observable (measured in alignment_test.cc): the rim alone fixes the axial offset
// (its size) and one combination of lateral offset and tilt per axis (its centre); it cannot
// tell a lateral shift from a tilt, whose image effects differ only at second order. Features
// at several elevations separate them, through the non-central distortion a lateral offset
// causes. The covariance says how well each is determined; check it before acting.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "calib/alignment_model.h"
#include "calib/rim_ellipse_fit.h"

namespace omnipolar {

struct AlignmentObservations {
  std::optional<Ellipse> rim;       // the fitted rim (a circle is an ellipse with equal axes)
  RowMatrixX2d feature_pixels;      // (N, 2) detected features
  RowMatrixX3d feature_directions;  // (N, 3) their scene directions in F (any length)
  double rim_sigma_px = 0.05;       // weights: the expected error of each
  double feature_sigma_px = 0.3;
};

struct AlignmentResult {
  Misplacement misplacement;
  // Covariance of (offset x, y, z [mm], tilt x, y [rad]); infinite diagonal entries where
  // the data do not determine a parameter.
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
  double rim_rms_px = 0.0, feature_rms_px = 0.0;
  bool usable = false;
  std::string message;  // Ceres' summary line
};

// Throws std::invalid_argument for a camera MisplacedCamera refuses or inconsistent shapes.
AlignmentResult Align(const Camera& nominal, const AlignmentObservations& observations,
                      const Misplacement& start = {});

// What the assembler should do to undo the misplacement, in mm and degrees ("move the camera
// 0.40 mm towards the mirror"), skipping corrections below the tolerances; a correction within
// 2 sigma of zero is reported as not determined instead. Axes are the mirror frame's (z along
// the mirror axis, from the camera towards the mirror).
std::vector<std::string> AlignmentAdvice(const AlignmentResult& result, double tolerance_mm = 0.02,
                                         double tolerance_deg = 0.02);

}  // namespace omnipolar
