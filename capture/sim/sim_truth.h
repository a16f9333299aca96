// The sim's true camera: how the simulated bench differs from the camera model the software
// believes (docs/design.md §5, §7). The default is exact: the sim then renders through the
// believed model itself, on the central path (scene_renderer.h), byte for byte as before.
//
// Conventions (frame F of the mirror, mm, z along the mirror axis from the camera towards the
// mirror; the believed perspective lens sits at F' = (0, 0, -2e)):
//   - offset_mm: the true lens centre C minus F';
//   - tilt_rad (x, y): the lens turned about its own centre by the rotation vector
//     (x, y, 0) of F, Q = exp([tilt]x); the lens frame from F is then Rc Q^T, so a ray c of the
//     lens frame is r = Q Rc^T c in F;
//   - distortion: OpenCV's radial-tangential (k1, k2, p1, p2) on the lens's normalised
//     coordinates (geometry/lens_distortion.h): pixel = K [Distort(x / z, y / z); 1]; it
//     replaces the base camera's lens, and without it the base camera's own lens is the true
//     one (TrueDistortion);
//   - camera: a camera record (the versioned JSON of omnipolar.save_camera) whose camera is
//     the true one instead of the believed one; offset, tilt and distortion apply on top.
// The camera's own body, which the mirror shows as the dark disc round its centre, is a disc of
// camera_radius_mm about C perpendicular to the true optical axis; by default the radius that
// makes the exact camera's disc the central renderer's cone of reflection_half_angle (12 deg):
// 2e tan(12 deg), 15.5 mm for the paper's mirror.
//
// Thread: plain values and pure functions.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "capture/status.h"
#include "geometry/camera.h"
#include "geometry/lens_distortion.h"

namespace omnipolar::capture {

inline constexpr double kMaxSimTiltDeg = 10.0;  // a tilt this large is an assembly error, not
                                                // a misalignment; refused
inline constexpr double kDefaultReflectionHalfAngleDeg = 12.0;  // the central renderer's disc

struct SimTruth {
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();
  Eigen::Vector2d tilt_rad = Eigen::Vector2d::Zero();
  RadTan distortion{};
  std::shared_ptr<const Camera> camera;  // from camera=FILE; null: the believed camera
  std::string camera_file;               // as given in the URI
  double camera_radius_mm = 0.0;         // 0: the default (see above)

  // No offset, tilt, distortion or camera of its own: the believed camera is the truth.
  bool exact() const;
};

// The radius of the camera's body that gives the exact camera the central renderer's disc.
double DefaultCameraRadiusMm(const Camera& camera);

// The camera the sim's frames are made by: truth.camera, else the believed one.
const Camera& TrueBaseCamera(const SimTruth& truth, const Camera& believed);

// The true lens: the URI's distortion (or camera=FILE's), which replaces the base camera's;
// without one, the base camera's own lens.
RadTan TrueDistortion(const SimTruth& truth, const Camera& base);

// kInvalidArgument naming the URI parameter, unless the truth can be rendered by `believed`
// (or truth.camera) at width x height: offset and tilt need a hyperbolic or elliptic camera
// with a rim; tilt below kMaxSimTiltDeg about each axis; the lens centre on the camera's side
// of the mirror, the mirror's vertex imaged inside the frame and at least half of the rim's
// circle too (otherwise the offset has lost the mirror from view); the distortion one-to-one
// (before its fold) over the whole rim.
Status CheckSimTruth(const SimTruth& truth, const Camera& believed, int width, int height);

// "a,b,c" -> n finite numbers; kInvalidArgument naming `key` otherwise.
Result<Eigen::VectorXd> ParseNumberList(const std::string& key, const std::string& text, int n);

// The camera of a camera record file (format "omnipolar-camera", version 1: model, parameters,
// K, Rc, distortion, rim_radius_mm, image_size_px; the fields the sim needs are checked,
// the rest ignored). kInvalidArgument naming the file and the field when it cannot be read;
// *distortion and *image_size (width, height; 0 when null) are filled.
Result<std::shared_ptr<const Camera>> ReadCameraRecord(const std::string& path, RadTan* distortion,
                                                       Eigen::Vector2i* image_size);

}  // namespace omnipolar::capture
