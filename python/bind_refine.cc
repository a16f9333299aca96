// Python bindings of pipeline/refine_motion.h: op.refine_motion.
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <optional>
#include <string>

#include "arrays.h"
#include "geometry/camera.h"
#include "geometry/check.h"
#include "pipeline/refine_motion.h"
#include "pipeline/refine_sampson.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;

RefineLoss LossFromName(const std::string& name) {
  if (name == "none") return RefineLoss::kNone;
  if (name == "huber") return RefineLoss::kHuber;
  if (name == "cauchy") return RefineLoss::kCauchy;
  ThrowInvalid("loss must be 'none', 'huber' or 'cauchy', got '" + name + "'");
}

// A (N,) boolean array (or anything numpy.asarray turns into one).
std::vector<bool> InlierMask(nb::handle obj) {
  nb::object a = nb::module_::import_("numpy").attr("asarray")(obj);
  const std::string dtype = nb::cast<std::string>(a.attr("dtype").attr("name"));
  const int ndim = nb::cast<int>(a.attr("ndim"));
  if (dtype != "bool" || ndim != 1) {
    ThrowInvalid("inliers must be a 1-D bool array, got dtype " + dtype + " and shape " +
                 nb::cast<std::string>(nb::repr(a.attr("shape"))));
  }
  return nb::cast<std::vector<bool>>(a.attr("tolist")());
}

nb::dict ToDict(const RefinedMotion& r) {
  nb::dict out;
  out["R"] = MatrixToNumpy(r.motion.R);
  out["t"] = ToNumpy(r.motion.t, {3});
  out["E"] = MatrixToNumpy(r.E);
  out["covariance"] = MatrixToNumpy(r.covariance);
  out["translation_basis"] = MatrixToNumpy(r.translation_basis);
  out["sigma_px"] = r.sigma_px;
  out["sigma_rotation_deg"] = r.sigma_rotation_deg;
  out["sigma_translation_deg"] = r.sigma_translation_deg;
  out["residuals_px"] = ToNumpy(r.residuals_px, {static_cast<size_t>(r.residuals_px.size())});
  out["cost"] = r.cost;
  out["iterations"] = r.iterations;
  out["converged"] = r.converged;
  out["time_ms"] = r.time_ms;
  out["leverage"] = ToNumpy(r.leverage, {static_cast<size_t>(r.leverage.size())});
  out["inliers"] = nb::module_::import_("numpy").attr("array")(r.inliers, "bool");
  out["num_inliers"] = r.num_inliers;
  out["selection_rounds"] = r.selection_rounds;
  return out;
}

}  // namespace

void BindRefine(nb::module_& m) {
  m.def(
      "refine_motion",
      [](nb::handle R, nb::handle t, nb::handle u1, nb::handle u2, const Camera& cam1,
         const Camera& cam2, const std::string& loss, double loss_scale_px,
         std::optional<double> sigma_px, int max_iterations,
         std::optional<double> inlier_threshold_sigma, int max_selection_rounds,
         nb::object inliers) {
        RefineOptions options;
        options.loss = LossFromName(loss);
        options.loss_scale_px = loss_scale_px;
        options.sigma_px = sigma_px;
        options.max_iterations = max_iterations;
        options.inlier_threshold_sigma = inlier_threshold_sigma;
        options.max_selection_rounds = max_selection_rounds;
        const Motion initial{AsMatrix3(R, "R"), AsVector3(t, "t")};
        const Points p1 = AsPoints(u1, 2, "u1"), p2 = AsPoints(u2, 2, "u2");
        std::optional<std::vector<bool>> mask;
        if (!inliers.is_none()) mask = InlierMask(inliers);
        RefinedMotion r;
        {
          nb::gil_scoped_release release;
          r = RefineMotion(initial, p1.rows<2>(), p2.rows<2>(), cam1, cam2, options,
                           mask ? &*mask : nullptr);
        }
        return ToDict(r);
      },
      "R"_a, "t"_a, "u1"_a, "u2"_a, "cam1"_a, "cam2"_a, nb::kw_only(), "loss"_a = "none",
      "loss_scale_px"_a = 1.0, "sigma_px"_a = nb::none(), "max_iterations"_a = 50,
      "inlier_threshold_sigma"_a = nb::none(), "max_selection_rounds"_a = 5,
      "inliers"_a = nb::none(),
      "Refines the motion (R, unit t; X2 = R (X1 - t)) over (N,2) pixel pairs, N >= 5, by "
      "minimising the Sampson error of b2^T E b1 = 0 in pixels over R on SO(3) and t on the "
      "unit sphere (Ceres, Levenberg-Marquardt). loss: 'none' | 'huber' | 'cauchy' with scale "
      "loss_scale_px. sigma_px: the pixel noise that scales the covariance; None estimates it "
      "(RMS over N - 5 dof without a loss, 1.4826 median |r| with one). "
      "inlier_threshold_sigma=k re-selects the pairs after each fit by their leave-one-out "
      "residual r / (1 - leverage) < k sigma and refits, at most max_selection_rounds fits "
      "(off when None: every pair is used). inliers: (N,) bool, the pairs of the first fit (e.g. "
      "estimate_essential_robust's); the others are used only if the selection admits them."
      "\n\n"
      "Returns a dict: R (3,3), t (3,) unit, E (3,3) = R [t]x, covariance (5,5) of (omega, "
      "delta) in rad^2 -- omega the rotation error vector in F2 (R_est = exp(omega) R), delta "
      "the direction error in translation_basis (3,2) at t -- sigma_px, sigma_rotation_deg and "
      "sigma_translation_deg (sqrt of each block's trace: predicted RMS angle errors), "
      "residuals_px (N,) signed, cost (1/2 sum rho(r^2), px^2), iterations, converged, "
      "time_ms, leverage (N,), inliers (N,) bool (the pairs in the final fit), num_inliers, "
      "selection_rounds. ValueError on bad input (shapes, N < 5, NaN, R not a rotation, "
      "|t| != 1, a "
      "pixel off its mirror, a bad option).");

  m.def(
      "sampson_error_px",
      [](nb::handle R, nb::handle t, nb::handle u1, nb::handle u2, const Camera& cam1,
         const Camera& cam2) {
        const Motion motion{AsMatrix3(R, "R"), AsVector3(t, "t")};
        const Points p1 = AsPoints(u1, 2, "u1"), p2 = AsPoints(u2, 2, "u2");
        Eigen::VectorXd errors;
        {
          nb::gil_scoped_release release;
          errors = SampsonErrorsPx(motion, p1.rows<2>(), p2.rows<2>(), cam1, cam2);
        }
        return ToNumpy(errors, {static_cast<size_t>(errors.size())});
      },
      "R"_a, "t"_a, "u1"_a, "u2"_a, "cam1"_a, "cam2"_a,
      "Signed Sampson error (px) of each (N,2) pixel pair under the motion (R, t; t used as a "
      "direction): the first-order distance in (u1, u2) from b2^T E b1 = 0, the residual "
      "refine_motion minimises. NaN where a pixel is not on its mirror.");
}

}  // namespace omnipolar::python
