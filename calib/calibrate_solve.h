// One Ceres stage of the calibration: the board-corner residuals of every view over a shared
// intrinsics block (calibrate_residual.h) and one pose block per view.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "calib/calibrate.h"

namespace ceres {
class LossFunction;
class Problem;
}  // namespace ceres

namespace omnipolar {

using PoseParams = std::array<double, 6>;  // angle-axis (rad), t (mm): X_F = R X_board + t
using IntrinsicParams = std::array<double, 13>;

PoseParams PoseParamsFrom(const BoardPose& pose);
BoardPose BoardPoseFrom(const PoseParams& params);

struct StageSettings {
  ModelId model = ModelId::kUnified;
  std::vector<int> free_intrinsics;  // IntrinsicIndex values; the others are held
  CalibrationLoss loss = CalibrationLoss::kHuber;
  double loss_scale_px = 1.0;
  int max_iterations = 200;
  bool covariance = false;
  const RimObservation* rim = nullptr;  // the rim's residuals too (mirror models only)
};

struct StageReport {
  bool converged = false;
  int iterations = 0;
  double final_cost = 0.0;  // the (robust) objective at the solution
  std::string message;
  Eigen::MatrixXd covariance;  // of the free intrinsics in their order, unit residual variance
};

// views: clean views (finite rows only); with settings.rim, kRimSamples rim residuals join
// them. Updates intrinsics and poses in place. The starting point must be evaluable (every
// corner imaged), see CornerResiduals.
StageReport SolveBoards(const std::vector<BoardView>& views, const StageSettings& settings,
                        IntrinsicParams* intrinsics, std::vector<PoseParams>* poses);

// Ceres' loss for `loss` leaving the quadratic at scale_px (nullptr: squared).
ceres::LossFunction* MakeLoss(CalibrationLoss loss, double scale_px);

// The rim's kRimSamples residuals (calibrate_residual.h) on the intrinsics block K, for a
// mirror model; nothing for the unified model.
void AddRimResiduals(ModelId model, const RimObservation& rim, CalibrationLoss loss,
                     double scale_px, double* K, ceres::Problem* problem);

// The sum of the squared rim residuals at these intrinsics and how many could be imaged.
struct RimFit {
  double sum2 = 0.0;
  int count = 0;
};
RimFit RimResidualsAt(ModelId model, const RimObservation& rim, const IntrinsicParams& K);

// The name of intrinsic k (an IntrinsicIndex) of `model` in results: fx, ..., xi / a_mm / b_mm.
std::string IntrinsicName(ModelId model, int k);

// (J^T J)^-1 of the free intrinsics (the first n_intrinsics tangent columns of `blocks`, the
// intrinsics first), the other blocks marginalised; empty when a gauge freedom is left open.
Eigen::MatrixXd IntrinsicsCovariance(ceres::Problem* problem, const std::vector<double*>& blocks,
                                     int n_intrinsics);

// The view's finite rows (board and pixel both); throws std::invalid_argument naming view
// `index` when its counts differ or its board is not planar (Z = 0).
BoardView CleanView(const BoardView& view, int index);

// The residuals (px, (N, 2)) of one view; false if some corner is not imaged.
bool CornerResiduals(ModelId model, const BoardView& view, const IntrinsicParams& intrinsics,
                     const PoseParams& pose, RowMatrixX2d* residuals);

}  // namespace omnipolar
