// Python bindings of the rig model fit (calib/rig_model_fit.h), into omnipolar._core.calib.
// omnipolar/calib/rig_model.py wraps it into the documented API (per-pair arrays in, a result
// object or RigModelUndetermined out).
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <sstream>

#include "arrays.h"
#include "calib/rig_model_fit.h"
#include "geometry/check.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;

// Row i of an (N, 9) array as a 3x3 matrix (the rows of the matrix, row-major).
Eigen::Matrix3d Matrix3Row(const Points& rows, Eigen::Index i) {
  Eigen::Matrix3d M;
  for (int k = 0; k < 9; ++k) M(k / 3, k % 3) = rows.rows<9>()(i, k);
  return M;
}

nb::dict FitRigModelPy(nb::handle readings, nb::handle R, nb::handle t,
                       nb::handle rotation_covariance, nb::handle sigma_translation_rad,
                       nb::handle turntable_axis, nb::handle turntable_point_mm,
                       nb::handle viewpoint_direction, double viewpoint_height_mm,
                       double huber_scale) {
  const Points q = AsPoints(readings, 4, "readings");
  const Points rotations = AsPoints(R, 9, "R");
  const Points translations = AsPoints(t, 3, "t");
  const Points covariances = AsPoints(rotation_covariance, 9, "rotation_covariance");
  const Points sigmas = AsPoints(sigma_translation_rad, 1, "sigma_translation_rad");
  for (const Points* p : {&rotations, &translations, &covariances, &sigmas}) {
    if (p->n != q.n) {
      std::ostringstream out;
      out << "every per-pair array must have one row per pair: readings has " << q.n
          << " rows, another has " << p->n;
      ThrowInvalid(out.str());
    }
  }
  std::vector<RigMotionPair> pairs(static_cast<size_t>(q.n));
  for (Eigen::Index i = 0; i < q.n; ++i) {
    RigMotionPair& p = pairs[static_cast<size_t>(i)];
    p.rail_a_mm = q.rows<4>()(i, 0);
    p.turntable_a_rad = q.rows<4>()(i, 1);
    p.rail_b_mm = q.rows<4>()(i, 2);
    p.turntable_b_rad = q.rows<4>()(i, 3);
    p.R = Matrix3Row(rotations, i);
    p.t = translations.rows<3>().row(i).transpose();
    p.rotation_covariance = Matrix3Row(covariances, i);
    p.sigma_translation_rad = sigmas.array.data()[i];  // (N, 1): one value a row
  }
  RigGauge gauge;
  gauge.turntable_axis = AsVector3(turntable_axis, "turntable_axis");
  gauge.turntable_point_mm = AsVector3(turntable_point_mm, "turntable_point_mm");
  gauge.viewpoint_direction = AsVector3(viewpoint_direction, "viewpoint_direction");
  gauge.viewpoint_height_mm = viewpoint_height_mm;
  RigModelFitOptions options;
  options.huber_scale = huber_scale;
  RigModelFit fit;
  {
    nb::gil_scoped_release release;
    fit = FitRigModel(pairs, gauge, options);
  }
  nb::dict out;
  out["determined"] = fit.determined;
  out["undetermined"] = fit.undetermined;
  out["message"] = fit.message;
  out["num_pairs"] = fit.num_pairs;
  if (!fit.determined) return out;
  out["viewpoint_offset_mm"] = fit.viewpoint_offset_mm;
  out["viewpoint_mm"] = ToNumpy(fit.viewpoint_mm, {3});
  out["camera_rotation"] = MatrixToNumpy(fit.camera_rotation);
  out["rail_direction"] = ToNumpy(fit.rail_direction, {3});
  out["covariance"] = MatrixToNumpy(fit.covariance);
  out["sigma"] = ToNumpy(fit.sigma, {static_cast<size_t>(kRigModelParameters)});
  out["variance_factor"] = fit.variance_factor;
  out["rms_rotation_residual_deg"] = fit.rms_rotation_residual_deg;
  out["rms_translation_residual_deg"] = fit.rms_translation_residual_deg;
  out["iterations"] = fit.iterations;
  return out;
}

}  // namespace

void BindCalibRig(nb::module_& calib) {
  calib.attr("RIG_MODEL_PARAMETERS") =
      std::vector<std::string>(kRigModelParameterNames.begin(), kRigModelParameterNames.end());
  calib.def("fit_rig_model", &FitRigModelPy, "readings"_a, "R"_a, "t"_a, "rotation_covariance"_a,
            "sigma_translation_rad"_a, "turntable_axis"_a, "turntable_point_mm"_a,
            "viewpoint_direction"_a, "viewpoint_height_mm"_a,
            "huber_scale"_a = RigModelFitOptions().huber_scale,
            "The rig model of a rail + turntable bench from the pairs' motions (hand-eye, "
            "calib/rig_model_fit.h). readings (N, 4): rail_a_mm, turntable_a_rad, rail_b_mm, "
            "turntable_b_rad; R (N, 9) and rotation_covariance (N, 9) row-major; t (N, 3) unit; "
            "sigma_translation_rad (N,). Returns a dict; determined=False lists the "
            "undetermined parameters.");
}

}  // namespace omnipolar::python
