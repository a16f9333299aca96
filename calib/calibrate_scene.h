// Calibration from boards fixed in one scene, seen from several camera poses (a rig moving the
// camera past them): one pose per image, X_F = R_f X_scene + t_f, and one per board,
// X_scene = R_b X_board + t_b, the first board's frame being the scene's. Free per-view poses
// let a shift of the principal point pass for a turn of the camera and let every board sit at
// an elevation of its own; one rigid scene seen from many poses pins both (docs/design.md §7).
//
// The start (the camera and every pose) comes from a per-view calibration (calibrate.h);
// omnipolar.calib.calibrate_scene builds it and relabels the corners of boards whose pattern
// is symmetric, which a detector may number from either end.
#pragma once

#include <optional>
#include <vector>

#include "calib/board_pose.h"
#include "calib/calibrate.h"

namespace omnipolar {

struct SceneView {
  int frame = 0;  // the image (camera pose) the view is from, 0..frames-1
  int board = 0;  // the board it shows, 0..boards-1; board 0 is the scene's frame
};

// The images tied to a rig's readings: image f's pose is X C_f W, with C_f the camera <- base
// pose that the rig's reading and model put it at (known), W the base <- scene pose and X a
// correction camera <- believed camera, both fitted. X turns freely; its translation across the
// camera's axis (x, y) is fitted with free_offset, and never along it: with the axis along a
// turntable's, a shift along it is the same for every image and W takes it. Free per-image
// poses let an image's height absorb an error of the rays' elevation; the rig's readings pin
// every image to the others (docs/design.md §7).
struct SceneRig {
  std::vector<BoardPose> cameras;  // C_f: camera <- base per image, from the rig (mm)
  BoardPose base;                  // W's start: base <- scene
  bool free_offset = true;
};

struct SceneStart {
  Camera camera = UnifiedCamera(1.0, Eigen::Matrix3d::Identity());  // of options.model
  std::vector<BoardPose> frames;  // camera <- scene, per image (unused when rig is given)
  std::vector<BoardPose> boards;  // scene <- board, per board (boards[0] is held)
  std::optional<SceneRig> rig;
};

struct SceneCalibration {
  CalibrationResult calibration;  // poses: each view's composed camera <- board pose
  std::vector<BoardPose> frames, boards;
  BoardPose base, correction;  // with a rig: W and X (identity without)
};

// Throws std::invalid_argument for views and ids that do not match, an id out of range, or a
// frame or board no view shows (the frames are the rig's cameras when a rig is given).
SceneCalibration CalibrateScene(const std::vector<BoardView>& views,
                                const std::vector<SceneView>& ids, const SceneStart& start,
                                const CalibrationOptions& options);

}  // namespace omnipolar
