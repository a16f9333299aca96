#include "calib/calibrate_scene.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <type_traits>

#include "calib/calibrate_fit.h"
#include "calib/calibrate_init.h"
#include "calib/calibrate_residual.h"
#include "calib/calibrate_solve.h"
#include "geometry/check.h"

namespace omnipolar {
namespace {

// A corner of a board in the scene: the board's pose in the scene, then the camera's.
template <typename Model>
struct SceneCornerResidual {
  SceneCornerResidual(const Eigen::Vector2d& corner_px, const Eigen::Vector3d& board_mm)
      : corner_(corner_px, board_mm) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* frame, const T* board, T* residual) const {
    // The board's point in the scene frame, then the corner residual of the frame's pose.
    const Eigen::Vector3d& X = corner_.board_mm();
    const T local[3] = {T(X.x()), T(X.y()), T(X.z())};
    T scene[3];
    ceres::AngleAxisRotatePoint(board, local, scene);
    for (int i = 0; i < 3; ++i) scene[i] += board[3 + i];
    return corner_.ImageOf(intrinsics, frame, scene, residual);
  }

 private:
  BoardCornerResidual<Model> corner_;
};

// The same corner in an image tied to the rig: scene -> base (W) -> the believed camera (C_f,
// known) -> the camera (X, the correction), then imaged.
template <typename Model>
struct RigSceneCornerResidual {
  RigSceneCornerResidual(const Eigen::Vector2d& corner_px, const Eigen::Vector3d& board_mm,
                         const BoardPose& rig_camera)
      : corner_(corner_px, board_mm), rig_camera_(rig_camera) {}

  template <typename T>
  bool operator()(const T* intrinsics, const T* correction, const T* base, const T* board,
                  T* residual) const {
    const Eigen::Vector3d& X = corner_.board_mm();
    const T local[3] = {T(X.x()), T(X.y()), T(X.z())};
    T scene[3], in_base[3], believed[3];
    ceres::AngleAxisRotatePoint(board, local, scene);
    for (int i = 0; i < 3; ++i) scene[i] += board[3 + i];
    ceres::AngleAxisRotatePoint(base, scene, in_base);
    for (int i = 0; i < 3; ++i) in_base[i] += base[3 + i];
    for (int i = 0; i < 3; ++i) {
      believed[i] = T(rig_camera_.t(i));
      for (int j = 0; j < 3; ++j) believed[i] += T(rig_camera_.R(i, j)) * in_base[j];
    }
    return corner_.ImageOf(intrinsics, correction, believed, residual);
  }

 private:
  BoardCornerResidual<Model> corner_;
  BoardPose rig_camera_;
};

size_t FrameCount(const SceneStart& start) {
  return start.rig ? start.rig->cameras.size() : start.frames.size();
}

void CheckIds(const std::vector<BoardView>& views, const std::vector<SceneView>& ids,
              const SceneStart& start) {
  if (ids.size() != views.size()) {
    std::ostringstream out;
    out << "scene ids: one per view, got " << ids.size() << " for " << views.size() << " views";
    ThrowInvalid(out.str());
  }
  const size_t frame_count = FrameCount(start);
  std::vector<bool> frame_seen(frame_count), board_seen(start.boards.size());
  for (size_t v = 0; v < ids.size(); ++v) {
    const SceneView& id = ids[v];
    if (id.frame < 0 || id.frame >= static_cast<int>(frame_count) || id.board < 0 ||
        id.board >= static_cast<int>(start.boards.size())) {
      std::ostringstream out;
      out << "view " << v << ": frame " << id.frame << " or board " << id.board << " out of range ("
          << frame_count << " frames, " << start.boards.size() << " boards)";
      ThrowInvalid(out.str());
    }
    frame_seen[id.frame] = board_seen[id.board] = true;
  }
  for (size_t f = 0; f < frame_seen.size(); ++f) {
    if (!frame_seen[f]) ThrowInvalid("scene: frame " + std::to_string(f) + " has no view");
  }
  for (size_t b = 0; b < board_seen.size(); ++b) {
    if (!board_seen[b]) ThrowInvalid("scene: board " + std::to_string(b) + " has no view");
  }
}

BoardPose Compose(const BoardPose& a, const BoardPose& b) { return {a.R * b.R, a.R * b.t + a.t}; }

}  // namespace

SceneCalibration CalibrateScene(const std::vector<BoardView>& input,
                                const std::vector<SceneView>& ids, const SceneStart& start,
                                const CalibrationOptions& options) {
  options.Check();
  CheckIds(input, ids, start);
  if (start.camera.model() != options.model) {
    ThrowInvalid("scene: the start camera is " + std::string(start.camera.model_name()) +
                 ", the calibration " + std::string(ModelName(options.model)));
  }
  std::vector<BoardView> views;
  for (size_t v = 0; v < input.size(); ++v)
    views.push_back(CleanView(input[v], static_cast<int>(v)));

  IntrinsicParams intrinsics = IntrinsicsOf(start.camera);
  std::vector<PoseParams> frames, boards;
  if (!start.rig) {
    for (const BoardPose& pose : start.frames) frames.push_back(PoseParamsFrom(pose));
  }
  for (const BoardPose& pose : start.boards) boards.push_back(PoseParamsFrom(pose));
  PoseParams correction{}, base{};  // X = I, W (with a rig)
  if (start.rig) base = PoseParamsFrom(start.rig->base);

  ceres::Problem problem;
  double* K = intrinsics.data();
  VisitModel(options.model, [&](auto m) {
    using Model = decltype(m);
    for (size_t v = 0; v < views.size(); ++v) {
      for (Eigen::Index i = 0; i < views[v].board_mm.rows(); ++i) {
        const Eigen::Vector2d px = views[v].corners_px.row(i).transpose();
        const Eigen::Vector3d mm = views[v].board_mm.row(i).transpose();
        ceres::LossFunction* loss = MakeLoss(options.loss, options.loss_scale_px);
        if (start.rig) {
          using Residual = RigSceneCornerResidual<Model>;
          auto* cost = new ceres::AutoDiffCostFunction<Residual, 2, kNumIntrinsics, 6, 6, 6>(
              new Residual(px, mm, start.rig->cameras[ids[v].frame]));
          problem.AddResidualBlock(cost, loss, K, correction.data(), base.data(),
                                   boards[ids[v].board].data());
        } else {
          using Residual = SceneCornerResidual<Model>;
          auto* cost = new ceres::AutoDiffCostFunction<Residual, 2, kNumIntrinsics, 6, 6>(
              new Residual(px, mm));
          problem.AddResidualBlock(cost, loss, K, frames[ids[v].frame].data(),
                                   boards[ids[v].board].data());
        }
      }
    }
  });
  int pose_dof = 6 * static_cast<int>(frames.size() + boards.size() - 1);
  if (start.rig) {
    // X's translation along the axis is W's to take; across it only with free_offset.
    const std::vector<int> held =
        start.rig->free_offset ? std::vector<int>{5} : std::vector<int>{3, 4, 5};
    problem.SetManifold(correction.data(), new ceres::SubsetManifold(6, held));
    pose_dof += 6 + 6 - static_cast<int>(held.size());
  }
  if (options.rim) {
    AddRimResiduals(options.model, *options.rim, options.loss, options.loss_scale_px, K, &problem);
  }
  problem.SetParameterBlockConstant(boards[0].data());  // the scene's frame
  const std::vector<int> free =
      FreeIntrinsics(options.model, options, !options.fix_skew,
                     options.distortion == LensDistortion::kRadTan, XiFree(options));
  std::vector<int> held;
  for (int k = 0; k < kNumIntrinsics; ++k) {
    if (std::find(free.begin(), free.end(), k) == free.end()) held.push_back(k);
  }
  if (!held.empty()) problem.SetManifold(K, new ceres::SubsetManifold(kNumIntrinsics, held));
  if (options.model == ModelId::kHyperbolic || options.model == ModelId::kElliptic) {
    problem.SetParameterLowerBound(K, kMirror1, 1e-6 * K[kMirror0]);
  }
  if (options.model == ModelId::kElliptic) {
    problem.SetParameterUpperBound(K, kMirror1, (1.0 - 1e-9) * K[kMirror0]);
  }
  if (options.model == ModelId::kUnified) problem.SetParameterLowerBound(K, kMirror0, 1e-9);

  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;  // ~150 parameters: the scene is small
  solver.max_num_iterations = options.max_iterations;
  solver.function_tolerance = 1e-10;  // a flat valley (b, f, k1, k2) creeps on below it
  solver.parameter_tolerance = 1e-10;
  solver.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);

  SceneCalibration out;
  CalibrationResult& r = out.calibration;
  r.camera = CameraFromIntrinsics(options.model, intrinsics, start.camera.rim_radius());
  r.distortion << intrinsics[kK1], intrinsics[kK2], intrinsics[kP1], intrinsics[kP2];
  for (const PoseParams& p : frames) out.frames.push_back(BoardPoseFrom(p));
  if (start.rig) {
    out.base = BoardPoseFrom(base);
    out.correction = BoardPoseFrom(correction);
    for (const BoardPose& camera : start.rig->cameras) {
      out.frames.push_back(Compose(out.correction, Compose(camera, out.base)));
    }
  }
  for (const PoseParams& p : boards) out.boards.push_back(BoardPoseFrom(p));
  double sum2 = 0.0;
  int corners = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    const BoardPose pose = Compose(out.frames[ids[v].frame], out.boards[ids[v].board]);
    RowMatrixX2d res;
    if (!CornerResiduals(options.model, views[v], intrinsics, PoseParamsFrom(pose), &res)) {
      ThrowInvalid("scene: a corner left the model's domain after the fit");
    }
    r.per_view_rms_px.push_back(
        std::sqrt(res.squaredNorm() / std::max<Eigen::Index>(1, res.rows())));
    r.poses.push_back(pose);
    sum2 += res.squaredNorm();
    corners += static_cast<int>(res.rows());
  }
  r.rms_px = std::sqrt(sum2 / std::max(1, corners));
  r.corners_used = corners;
  const RimFit rim =
      options.rim ? RimResidualsAt(options.model, *options.rim, intrinsics) : RimFit{};
  if (rim.count > 0) r.rim_rms_px = std::sqrt(rim.sum2 / rim.count);
  r.iterations = static_cast<int>(summary.iterations.size());
  r.converged = summary.termination_type == ceres::CONVERGENCE;
  r.solver_message = summary.message;
  for (int k : free) r.parameter_names.push_back(IntrinsicName(options.model, k));
  if (summary.IsSolutionUsable()) {
    std::vector<double*> blocks = {K};
    for (PoseParams& p : frames) blocks.push_back(p.data());
    if (start.rig) blocks.insert(blocks.end(), {correction.data(), base.data()});
    for (size_t b = 1; b < boards.size(); ++b) blocks.push_back(boards[b].data());
    const Eigen::MatrixXd covariance =
        IntrinsicsCovariance(&problem, blocks, static_cast<int>(free.size()));
    const int dof = 2 * corners + rim.count - static_cast<int>(free.size()) - pose_dof;
    if (covariance.size() > 0 && dof > 0) r.covariance = covariance * ((sum2 + rim.sum2) / dof);
  }
  return out;
}

}  // namespace omnipolar
