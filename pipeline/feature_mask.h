// The part of a catadioptric image where features are worth detecting: the mirror annulus,
// inside the rim and outside the camera's own reflection, each border pulled in by a margin so
// that no descriptor window straddles it (the rim and the reflection disc are sharp edges that
// would otherwise collect corners of their own, the same in every view).
#pragma once

#include <opencv2/core/mat.hpp>

#include "geometry/camera.h"

namespace omnipolar {

// A width x height CV_8U mask, 255 where features may be detected, 0 elsewhere:
//   - outside: beyond the rim (Camera::RimPixels; the image frame when the mirror has no edge),
//     and within margin_px of the rim and of the image frame;
//   - inside: the camera's reflection, the pixels whose bearing is within
//     reflection_half_angle_rad of the bearing seen at the image of the mirror axis (u ~ K Rc e_z,
//     as capture/sim's SceneRenderer draws it), grown by margin_px. 0 draws no disc (and no
//     margin round it); so does a camera that does not image its axis.
// Both borders are polygons of 360 projected points, filled at 1/16 px precision: the mask costs
// a fill of the image, not a back-projection per pixel. Pixels that do not back-project for
// another reason (e.g. beyond the unified model's horizon) are not masked here; MatchFeatures
// drops their matches by their NaN bearings.
//
// Throws std::invalid_argument for a size outside 1..16384, a half-angle outside [0, pi/2) or a
// margin outside [0, 1000] px (or non-finite).
cv::Mat AnnulusMask(const Camera& cam, int width, int height, double reflection_half_angle_rad,
                    double margin_px);

// The checks AnnulusMask makes of its half-angle and margin, for callers that validate options
// before any work. Throws std::invalid_argument.
void CheckAnnulusOptions(double reflection_half_angle_rad, double margin_px);

}  // namespace omnipolar
