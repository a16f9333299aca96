// One path of the calibration from a unified start to the model's own fit (calibrate.h
// describes the stages); Calibrate runs it from several starts and keeps the best.
#pragma once

#include <vector>

#include "calib/calibrate.h"
#include "calib/calibrate_solve.h"

namespace omnipolar {

struct FitCandidate {
  IntrinsicParams intrinsics;
  std::vector<PoseParams> poses;
  StageReport report;
  std::vector<int> free_intrinsics;  // of the final stage
  StageSettings final_stage;
};

// Whether xi (or the mirror shape it stands for) is estimated.
bool XiFree(const CalibrationOptions& options);

// The intrinsics a fit of `model` estimates under `options` (IntrinsicIndex values, sorted).
std::vector<int> FreeIntrinsics(ModelId model, const CalibrationOptions& options, bool skew,
                                bool distortion, bool xi);

// From a unified start with its poses: the unified fit (no skew, no distortion; xi = 1 for the
// parabolic mirror), for a mirror model the exact conversion, then every free parameter.
// hold_xi: keep the start's xi in the first fit, so that a start away from the no-distortion
// minimum explores its own part of the valley.
FitCandidate FitFrom(IntrinsicParams intrinsics, std::vector<PoseParams> poses,
                     const std::vector<BoardView>& views, const CalibrationOptions& options,
                     bool hold_xi);

}  // namespace omnipolar
