// Pose of a planar board from the bearings of its corners: the linear (DLT) start of the
// calibration. A central camera sees corner (X, Y, 0) of the board along d ~ [r1 r2 t] (X, Y, 1),
// so the 3x3 H = [r1 r2 t] solves d x (H x) = 0 linearly, whatever the mirror.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "geometry/camera.h"

namespace omnipolar {

// X_F = R X_board + t (mm).
struct BoardPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// board_xy: (N, 2) corner positions on the board plane Z = 0 (mm); bearings: (N, 3) unit rays
// from F. Needs N >= 4 corners not all on one line; returns nullopt when the system is
// degenerate or a row is not finite.
std::optional<BoardPose> BoardPoseFromBearings(const Eigen::Ref<const RowMatrixX2d>& board_xy,
                                               const Eigen::Ref<const RowMatrixX3d>& bearings);

}  // namespace omnipolar
