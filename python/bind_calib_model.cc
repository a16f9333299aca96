// Python bindings of the checkerboard calibration (calib/calibrate.h) and the exact
// mirror <-> unified conversion (calib/model_conversion.h), into omnipolar._core.calib.
// omnipolar/calib/board.py wraps them into the documented API.
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <sstream>

#include "arrays.h"
#include "calib/calibrate.h"
#include "calib/calibrate_scene.h"
#include "calib/model_conversion.h"
#include "camera_objects.h"
#include "geometry/check.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;

ModelId ModelFromName(const std::string& name) {
  if (name == "hyperbolic") return ModelId::kHyperbolic;
  if (name == "elliptic") return ModelId::kElliptic;
  if (name == "parabolic") return ModelId::kParabolic;
  if (name == "unified") return ModelId::kUnified;
  ThrowInvalid("model must be \"hyperbolic\", \"elliptic\", \"parabolic\" or \"unified\", got \"" +
               name + "\"");
}

CalibrationLoss LossFromName(const std::string& name) {
  if (name == "huber") return CalibrationLoss::kHuber;
  if (name == "cauchy") return CalibrationLoss::kCauchy;
  if (name == "squared" || name == "none") return CalibrationLoss::kSquared;
  ThrowInvalid("loss must be \"huber\", \"cauchy\" or \"squared\", got \"" + name + "\"");
}

LensDistortion DistortionFromName(const std::string& name) {
  if (name == "none") return LensDistortion::kNone;
  if (name == "radtan") return LensDistortion::kRadTan;
  ThrowInvalid("distortion must be \"none\" or \"radtan\", got \"" + name + "\"");
}

std::vector<BoardView> ViewsFrom(const nb::sequence& object_points,
                                 const nb::sequence& image_points) {
  const size_t n = nb::len(object_points);
  if (nb::len(image_points) != n) {
    std::ostringstream out;
    out << "object_points and image_points must list the same views, got " << n << " and "
        << nb::len(image_points);
    ThrowInvalid(out.str());
  }
  std::vector<BoardView> views(n);
  for (size_t v = 0; v < n; ++v) {
    const std::string tag = "object_points[" + std::to_string(v) + "]";
    const Points X = AsPoints(object_points[v], 3, tag.c_str());
    views[v].board_mm = X.rows<3>();
    nb::handle u = image_points[v];
    if (u.is_none()) continue;  // the detection failed
    const std::string utag = "image_points[" + std::to_string(v) + "]";
    const InArray a = AsArray(u, utag.c_str());
    if (a.size() == 0) continue;
    const Points U = AsPoints(u, 2, utag.c_str(), /*allow_nan=*/true);
    views[v].corners_px = U.rows<2>();
  }
  return views;
}

nb::dict ResultDict(const CalibrationResult& r) {
  nb::dict d;
  d["camera"] = CameraObject(r.camera);
  d["distortion"] = ToNumpy(r.distortion, {4});
  d["rms_px"] = r.rms_px;
  d["rim_rms_px"] = r.rim_rms_px;
  d["per_view_rms_px"] = r.per_view_rms_px;
  nb::list poses;
  for (const auto& pose : r.poses) {
    if (!pose) {
      poses.append(nb::none());
    } else {
      poses.append(nb::make_tuple(MatrixToNumpy(pose->R), ToNumpy(pose->t, {3})));
    }
  }
  d["poses"] = poses;
  nb::list rejected;
  for (const auto& [index, reason] : r.rejected) rejected.append(nb::make_tuple(index, reason));
  d["rejected"] = rejected;
  d["covariance"] = MatrixToNumpy(r.covariance);
  d["parameter_names"] = r.parameter_names;
  d["corners_used"] = r.corners_used;
  d["iterations"] = r.iterations;
  d["converged"] = r.converged;
  d["solver_message"] = r.solver_message;
  return d;
}

CalibrationOptions OptionsFrom(const std::string& model, std::pair<int, int> image_size,
                               std::optional<const Camera*> initial, const std::string& loss,
                               double loss_scale_px, const std::string& distortion, bool fix_skew,
                               bool fix_tilt, std::optional<double> fix_xi,
                               std::optional<double> mirror_scale_mm, int max_iterations,
                               std::optional<std::array<double, 4>> rim) {
  CalibrationOptions options;
  options.model = ModelFromName(model);
  options.image_width = image_size.first;
  options.image_height = image_size.second;
  if (initial && *initial) options.initial = **initial;
  options.loss = LossFromName(loss);
  options.loss_scale_px = loss_scale_px;
  options.distortion = DistortionFromName(distortion);
  options.fix_skew = fix_skew;
  options.fix_tilt = fix_tilt;
  options.fix_xi = fix_xi;
  options.mirror_scale_mm = mirror_scale_mm;
  options.max_iterations = max_iterations;
  if (rim) {  // (centre u, centre v, radius) px, rim radius mm
    options.rim = RimObservation{Eigen::Vector2d((*rim)[0], (*rim)[1]), (*rim)[2], (*rim)[3]};
  }
  return options;
}

BoardPose PoseFrom(nb::handle pose, const std::string& what) {
  nb::sequence pair = nb::cast<nb::sequence>(pose);
  if (nb::len(pair) != 2) ThrowInvalid(what + " must be (R, t)");
  BoardPose out;
  out.R = AsMatrix3(pair[0], (what + " R").c_str());
  out.t = AsVector3(pair[1], (what + " t").c_str());
  return out;
}

std::vector<BoardPose> PosesFrom(const nb::sequence& poses, const std::string& what) {
  std::vector<BoardPose> out;
  for (size_t i = 0; i < nb::len(poses); ++i) {
    out.push_back(PoseFrom(poses[i], what + "[" + std::to_string(i) + "]"));
  }
  return out;
}

nb::list PosesList(const std::vector<BoardPose>& poses) {
  nb::list out;
  for (const BoardPose& pose : poses) {
    out.append(nb::make_tuple(MatrixToNumpy(pose.R), ToNumpy(pose.t, {3})));
  }
  return out;
}

}  // namespace

void BindCalibModel(nb::module_& calib) {
  calib.def(
      "_calibrate",
      [](nb::sequence object_points, nb::sequence image_points, const std::string& model,
         std::pair<int, int> image_size, std::optional<const Camera*> initial,
         const std::string& loss, double loss_scale_px, const std::string& distortion,
         bool fix_skew, bool fix_tilt, std::optional<double> fix_xi,
         std::optional<double> mirror_scale_mm, int max_iterations,
         std::optional<std::array<double, 4>> rim) {
        const CalibrationOptions options =
            OptionsFrom(model, image_size, initial, loss, loss_scale_px, distortion, fix_skew,
                        fix_tilt, fix_xi, mirror_scale_mm, max_iterations, rim);
        const std::vector<BoardView> views = ViewsFrom(object_points, image_points);
        CalibrationResult result;
        {
          nb::gil_scoped_release release;
          result = Calibrate(views, options);
        }
        return ResultDict(result);
      },
      "object_points"_a, "image_points"_a, "model"_a, "image_size"_a, "initial"_a = nb::none(),
      "loss"_a = "huber", "loss_scale_px"_a = 1.0, "distortion"_a = "none", "fix_skew"_a = false,
      "fix_tilt"_a = false, "fix_xi"_a = nb::none(), "mirror_scale_mm"_a = nb::none(),
      "max_iterations"_a = 200, "rim"_a = nb::none(),
      "Raw calibration; use omnipolar.calib.calibrate.");

  calib.def(
      "_calibrate_scene",
      [](nb::sequence object_points, nb::sequence image_points,
         std::vector<std::pair<int, int>> frame_board, const Camera* camera, nb::sequence frames,
         nb::sequence boards, const std::string& model, std::pair<int, int> image_size,
         const std::string& loss, double loss_scale_px, const std::string& distortion,
         bool fix_skew, bool fix_tilt, std::optional<double> fix_xi,
         std::optional<double> mirror_scale_mm, int max_iterations,
         std::optional<std::array<double, 4>> rim, std::optional<nb::sequence> rig_cameras,
         std::optional<nb::object> rig_base, bool free_offset) {
        const CalibrationOptions options =
            OptionsFrom(model, image_size, std::nullopt, loss, loss_scale_px, distortion, fix_skew,
                        fix_tilt, fix_xi, mirror_scale_mm, max_iterations, rim);
        const std::vector<BoardView> views = ViewsFrom(object_points, image_points);
        std::vector<SceneView> ids;
        for (const auto& [frame, board] : frame_board) ids.push_back({frame, board});
        SceneStart start{*camera, PosesFrom(frames, "frames"), PosesFrom(boards, "boards"),
                         std::nullopt};
        if (rig_cameras.has_value() != rig_base.has_value()) {
          ThrowInvalid("scene: rig_cameras and rig_base come together");
        }
        if (rig_cameras) {
          start.rig = SceneRig{PosesFrom(*rig_cameras, "rig_cameras"),
                               PoseFrom(*rig_base, "rig_base"), free_offset};
        }
        SceneCalibration result;
        {
          nb::gil_scoped_release release;
          result = CalibrateScene(views, ids, start, options);
        }
        nb::dict d = ResultDict(result.calibration);
        d["frames"] = PosesList(result.frames);
        d["boards"] = PosesList(result.boards);
        if (start.rig) {
          d["rig_base"] = PosesList({result.base})[0];
          d["rig_correction"] = PosesList({result.correction})[0];
        }
        return d;
      },
      "object_points"_a, "image_points"_a, "frame_board"_a, "camera"_a, "frames"_a, "boards"_a,
      "model"_a, "image_size"_a, "loss"_a, "loss_scale_px"_a, "distortion"_a, "fix_skew"_a,
      "fix_tilt"_a, "fix_xi"_a.none(), "mirror_scale_mm"_a.none(), "max_iterations"_a,
      "rim"_a.none(), "rig_cameras"_a = nb::none(), "rig_base"_a = nb::none(),
      "free_offset"_a = true, "Raw scene calibration; use omnipolar.calib.calibrate_scene.");

  calib.def(
      "unified_from_mirror",
      [](const Camera& mirror) {
        const UnifiedEquivalent u = UnifiedFromMirror(mirror);
        return nb::make_tuple(CameraObject(u.camera), MatrixToNumpy(u.unified_from_mirror));
      },
      "camera"_a,
      "The exact UnifiedCamera of a mirror camera with an aligned lens (Rc about z), and the "
      "3x3 frame map D with X_unified = D X_F (a reflection: a mirror reverses handedness).");

  calib.def(
      "mirror_from_unified",
      [](const Camera& unified, const std::string& model, double scale_mm) {
        if (unified.model() != ModelId::kUnified) {
          ThrowInvalid("mirror_from_unified needs a UnifiedCamera, got a " +
                       std::string(unified.model_name()) + " camera");
        }
        const MirrorEquivalent m = MirrorFromUnified(
            UnifiedCamera(unified.mirror_params()[0], unified.K(), unified.distortion()),
            ModelFromName(model), scale_mm);
        return nb::make_tuple(CameraObject(m.camera), MatrixToNumpy(m.mirror_from_unified));
      },
      "camera"_a, "model"_a, "scale_mm"_a,
      "The exact mirror camera (\"hyperbolic\" / \"elliptic\": 0 < xi < 1, scale_mm = a; "
      "\"parabolic\": xi = 1, scale_mm = b) of a UnifiedCamera, and X_F = D X_unified.");
}

}  // namespace omnipolar::python
