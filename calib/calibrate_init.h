// The start of the calibration: a unified camera (xi = 1, a searched focal length, the principal
// point at the image centre, or a given camera) and each view's linear board pose.
#pragma once

#include <optional>
#include <vector>

#include "calib/calibrate.h"
#include "calib/calibrate_solve.h"

namespace omnipolar {

IntrinsicParams IntrinsicsOf(const Camera& camera);  // K, mirror parameters, tilt, distortion
// The camera of these intrinsics, with their distortion; rim_radius passed through.
Camera CameraFromIntrinsics(ModelId model, const IntrinsicParams& intrinsics,
                            double rim_radius = kNoRim);

// Each view's DLT pose from the bearings `camera` gives its corners; nullopt where it fails.
std::vector<std::optional<PoseParams>> LinearPoses(const Camera& camera,
                                                   const std::vector<BoardView>& views);

// Robust score of a camera with its linear poses: the sum over views of the median squared
// reprojection error (px^2); views without a pose count as a whole image width off.
double LinearPoseScore(const Camera& camera, const std::vector<BoardView>& views, double width_px);

// The unified camera with this xi whose focal length, on a log grid from 0.05 to 2 image
// diagonals (times xi), scores best; the principal point is the image centre.
UnifiedCamera SearchUnifiedStart(const std::vector<BoardView>& views, int width, int height,
                                 double xi = 1.0);

}  // namespace omnipolar
