#include "calib/calibrate.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <type_traits>

#include "calib/calibrate_fit.h"
#include "calib/calibrate_init.h"
#include "calib/calibrate_residual.h"
#include "calib/calibrate_solve.h"
#include "calib/model_conversion.h"
#include "geometry/check.h"

namespace omnipolar {
namespace {

// A board pose (6 numbers) needs more than 3 corners; 6 leaves a margin for the DLT.
constexpr int kMinCorners = 6;
// Further starts of the search (the first is xi = 1): below, near and well above the parabolic
// value, where real lenses and mirrors put it.
constexpr double kExtraXiStarts[] = {0.6, 1.6, 2.4};

// The unified start camera: the given one (its unified equivalent with the tilt dropped), or
// the grid search.
UnifiedCamera StartCamera(const std::vector<BoardView>& views, const CalibrationOptions& o) {
  if (!o.initial) return SearchUnifiedStart(views, o.image_width, o.image_height);
  if (o.initial->model() == ModelId::kUnified) {
    return UnifiedCamera(o.initial->mirror_params()[0], o.initial->K(), o.initial->distortion());
  }
  IntrinsicParams p = IntrinsicsOf(*o.initial);
  p[kTiltX] = p[kTiltY] = 0.0;
  return UnifiedFromMirror(CameraFromIntrinsics(o.initial->model(), p)).camera;
}

}  // namespace

void CalibrationOptions::Check() const {
  if (image_width <= 0 || image_height <= 0) {
    std::ostringstream out;
    out << "image_size must be positive (w, h) px, got (" << image_width << ", " << image_height
        << ")";
    ThrowInvalid(out.str());
  }
  CheckPositive(loss_scale_px, "loss_scale_px");
  if (mirror_scale_mm) CheckPositive(*mirror_scale_mm, "mirror_scale_mm");
  if (fix_xi && (model != ModelId::kUnified || !(*fix_xi > 0.0))) {
    ThrowInvalid("fix_xi is for the unified model and must be > 0");
  }
  if (max_iterations < 1) ThrowInvalid("max_iterations must be >= 1");
  if (rim) {
    if (model == ModelId::kUnified) ThrowInvalid("rim: the unified model has no mirror rim");
    if (!mirror_scale_mm && !(initial && initial->model() == model)) {
      ThrowInvalid("rim: needs mirror_scale_mm (the rim's millimetres are the data sheet's)");
    }
    CheckPositive(rim->radius_px, "rim.radius_px");
    CheckPositive(rim->rim_radius_mm, "rim.rim_radius_mm");
    if (!rim->center_px.allFinite()) ThrowInvalid("rim.center_px must be finite");
  }
}

CalibrationResult Calibrate(const std::vector<BoardView>& views,
                            const CalibrationOptions& options) {
  options.Check();
  CalibrationResult result;
  const int n_views = static_cast<int>(views.size());
  result.per_view_rms_px.assign(n_views, std::numeric_limits<double>::quiet_NaN());
  result.poses.assign(n_views, std::nullopt);

  std::vector<BoardView> used;
  std::vector<int> used_index;
  for (int v = 0; v < n_views; ++v) {
    if (views[v].corners_px.rows() == 0) {
      result.rejected.emplace_back(v, "no corners: the detection failed");
      continue;
    }
    BoardView clean = CleanView(views[v], v);
    if (clean.board_mm.rows() < kMinCorners) {
      std::ostringstream out;
      out << "only " << clean.board_mm.rows() << " finite corners, need " << kMinCorners;
      result.rejected.emplace_back(v, out.str());
      continue;
    }
    used.push_back(std::move(clean));
    used_index.push_back(v);
  }

  // Start: unified camera, linear poses; views whose pose fails or does not image are dropped.
  const UnifiedCamera start = StartCamera(used, options);
  IntrinsicParams intrinsics = IntrinsicsOf(start);
  const auto linear = LinearPoses(start, used);
  std::vector<BoardView> fit_views;
  std::vector<int> fit_index;
  std::vector<PoseParams> poses;
  for (size_t k = 0; k < used.size(); ++k) {
    RowMatrixX2d r;
    if (!linear[k]) {
      result.rejected.emplace_back(used_index[k], "the linear board pose failed (degenerate)");
    } else if (!CornerResiduals(ModelId::kUnified, used[k], intrinsics, *linear[k], &r)) {
      result.rejected.emplace_back(used_index[k], "a corner is not imaged by the start camera");
    } else {
      fit_views.push_back(used[k]);
      fit_index.push_back(used_index[k]);
      poses.push_back(*linear[k]);
    }
  }
  std::sort(result.rejected.begin(), result.rejected.end());
  if (fit_views.empty()) ThrowInvalid("no view left to calibrate from (see the rejections)");

  // Multi-start over xi: the xi / focal length / distortion valley of real sets has several
  // minima (the Mei set with distortion: 1.05 px from xi = 1, 0.36 px from OpenCV's xi = 1.9),
  // so each start is fitted through and the lowest objective kept.
  std::vector<FitCandidate> candidates = {FitFrom(intrinsics, poses, fit_views, options, false)};
  if (!options.initial && XiFree(options)) {
    for (double xi : kExtraXiStarts) {
      // The mirror models clamp xi below 1: starts above it would repeat the clamped one.
      if (options.model != ModelId::kUnified && xi > 1.0) continue;
      const UnifiedCamera other =
          SearchUnifiedStart(used, options.image_width, options.image_height, xi);
      // Each view's linear pose under this start, or the first start's where that one does not
      // image every corner (a start with xi > 1 images less of the sphere).
      const IntrinsicParams other_intrinsics = IntrinsicsOf(other);
      const auto other_linear = LinearPoses(other, fit_views);
      std::vector<PoseParams> other_poses;
      for (size_t k = 0; k < fit_views.size(); ++k) {
        RowMatrixX2d r;
        for (const auto& p : {other_linear[k], std::optional<PoseParams>(poses[k])}) {
          if (p && CornerResiduals(ModelId::kUnified, fit_views[k], other_intrinsics, *p, &r)) {
            other_poses.push_back(*p);
            break;
          }
        }
        if (other_poses.size() != k + 1) break;  // this start cannot see every view: skip it
      }
      if (other_poses.size() != fit_views.size()) continue;
      candidates.push_back(FitFrom(other_intrinsics, other_poses, fit_views, options, false));
      candidates.push_back(FitFrom(other_intrinsics, other_poses, fit_views, options, true));
    }
  }
  const FitCandidate& best = *std::min_element(candidates.begin(), candidates.end(),
                                               [](const FitCandidate& x, const FitCandidate& y) {
                                                 return x.report.final_cost < y.report.final_cost;
                                               });
  intrinsics = best.intrinsics;
  poses = best.poses;
  // The covariance at the chosen solution only (the solver restarts at its minimum).
  StageSettings covariance_stage = best.final_stage;
  covariance_stage.covariance = true;
  StageReport report = SolveBoards(fit_views, covariance_stage, &intrinsics, &poses);
  report.iterations += best.report.iterations;
  report.converged = best.report.converged;
  report.message = best.report.message;
  const ModelId model = options.model;
  const std::vector<int> free_intrinsics = best.free_intrinsics;

  const double rim = options.initial ? options.initial->rim_radius() : kNoRim;
  result.camera = CameraFromIntrinsics(model, intrinsics, rim);
  result.distortion << intrinsics[kK1], intrinsics[kK2], intrinsics[kP1], intrinsics[kP2];
  double sum2 = 0.0;
  int corners = 0;
  for (size_t k = 0; k < fit_views.size(); ++k) {
    RowMatrixX2d r;
    if (!CornerResiduals(model, fit_views[k], intrinsics, poses[k], &r)) {
      ThrowInvalid("internal: a corner left the model's domain after the fit");
    }
    const double view2 = r.squaredNorm();
    result.per_view_rms_px[fit_index[k]] = std::sqrt(view2 / r.rows());
    result.poses[fit_index[k]] = BoardPoseFrom(poses[k]);
    sum2 += view2;
    corners += static_cast<int>(r.rows());
  }
  result.rms_px = std::sqrt(sum2 / corners);
  const RimFit rim_fit = options.rim ? RimResidualsAt(model, *options.rim, intrinsics) : RimFit{};
  if (rim_fit.count > 0) result.rim_rms_px = std::sqrt(rim_fit.sum2 / rim_fit.count);
  result.corners_used = corners;
  result.iterations = report.iterations;
  result.converged = report.converged;
  result.solver_message = report.message;
  for (int k : free_intrinsics) result.parameter_names.push_back(IntrinsicName(model, k));
  const int dof = 2 * corners + rim_fit.count - static_cast<int>(free_intrinsics.size()) -
                  6 * static_cast<int>(fit_views.size());
  if (report.covariance.size() > 0 && dof > 0) {
    result.covariance = report.covariance * ((sum2 + rim_fit.sum2) / dof);
  }
  return result;
}

}  // namespace omnipolar
