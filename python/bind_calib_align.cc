// Python bindings of the target alignment (omnipolar._core.calib): the misplaced camera's model
// (calib/alignment_model.h), the camera's reflection (calib/reflection_disc.h), corner tracking
// (calib/target_corners.h) and the joint estimate (calib/alignment.h). The pure-Python face is
// python/omnipolar/calib/alignment.py.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <cmath>
#include <opencv2/core/mat.hpp>

#include "arrays.h"
#include "calib/alignment.h"
#include "calib/reflection_disc.h"
#include "calib/target_corners.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;
using ImageIn = nb::ndarray<const std::uint8_t, nb::c_contig, nb::device::cpu>;

cv::Mat View(const ImageIn& image) {
  if (image.ndim() == 2) {
    return cv::Mat(static_cast<int>(image.shape(0)), static_cast<int>(image.shape(1)), CV_8UC1,
                   const_cast<std::uint8_t*>(image.data()));
  }
  if (image.ndim() == 3 && image.shape(2) == 3) {
    return cv::Mat(static_cast<int>(image.shape(0)), static_cast<int>(image.shape(1)), CV_8UC3,
                   const_cast<std::uint8_t*>(image.data()));
  }
  throw nb::value_error("image must be (H, W) or (H, W, 3) uint8");
}

RadTan AsRadTan(nb::handle obj) {
  RadTan d{};
  if (obj.is_none()) return d;
  const Points p = AsPoints(obj, 4, "distortion");
  if (!p.single) throw nb::value_error("distortion must be (k1, k2, p1, p2)");
  for (int i = 0; i < 4; ++i) d[i] = p.array.data()[i];
  return d;
}

Misplacement AsMisplacement(nb::handle offset_mm, nb::handle tilt_rad) {
  Misplacement m;
  if (!offset_mm.is_none()) m.offset_mm = AsVector3(offset_mm, "offset_mm");
  if (!tilt_rad.is_none()) m.tilt_rad = AsVector2(tilt_rad, "tilt_rad");
  return m;
}

RowMatrixX2d Rows2(nb::handle obj, const char* name, bool allow_nan = false) {
  if (obj.is_none()) return RowMatrixX2d(0, 2);
  const Points p = AsPoints(obj, 2, name, allow_nan);
  return p.rows<2>();
}

RowMatrixX3d Rows3(nb::handle obj, const char* name) {
  if (obj.is_none()) return RowMatrixX3d(0, 3);
  const Points p = AsPoints(obj, 3, name);
  return p.rows<3>();
}

nb::dict AlignBound(const Camera& cam, nb::handle rim_points, nb::handle disc_points,
                    nb::handle target_pixels, nb::handle target_points, nb::handle distortion,
                    double camera_radius_mm, nb::handle start_offset_mm, nb::handle start_tilt_rad,
                    double rim_sigma_px, double disc_sigma_px, double target_sigma_px,
                    nb::handle prior_sigma, int max_iterations, bool fit_distortion) {
  AlignmentObservations obs;
  obs.rim_points = Rows2(rim_points, "rim_points");
  obs.disc_points = Rows2(disc_points, "disc_points");
  obs.target_pixels = Rows2(target_pixels, "target_pixels");
  obs.target_points = Rows3(target_points, "target_points");
  obs.distortion = AsRadTan(distortion);
  obs.fit_distortion = fit_distortion;
  obs.camera_radius_mm = camera_radius_mm;
  obs.rim_sigma_px = rim_sigma_px;
  obs.disc_sigma_px = disc_sigma_px;
  obs.target_sigma_px = target_sigma_px;
  if (!prior_sigma.is_none()) {
    const Points prior = AsPoints(prior_sigma, 5, "prior_sigma");
    for (int i = 0; i < 5; ++i) obs.prior_sigma(i) = prior.array.data()[i];
  }
  if (max_iterations < 1) throw nb::value_error("max_iterations must be >= 1");
  obs.max_iterations = max_iterations;
  const Misplacement start = AsMisplacement(start_offset_mm, start_tilt_rad);
  AlignmentResult r;
  {
    nb::gil_scoped_release release;
    r = Align(cam, obs, start);
  }
  nb::dict out;
  out["offset_mm"] = ToNumpy(r.misplacement.offset_mm, {3});
  out["tilt_rad"] = ToNumpy(r.misplacement.tilt_rad, {2});
  out["covariance"] = MatrixToNumpy(r.covariance);
  out["camera_radius_mm"] = r.camera_radius_mm;
  out["distortion"] = ToNumpy(
      Eigen::Vector4d(r.distortion[0], r.distortion[1], r.distortion[2], r.distortion[3]), {4});
  out["distortion_covariance"] = MatrixToNumpy(r.distortion_covariance);
  out["rim_rms_px"] = r.rim_rms_px;
  out["disc_rms_px"] = r.disc_rms_px;
  out["target_rms_px"] = r.target_rms_px;
  out["usable"] = r.usable;
  out["message"] = r.message;
  return out;
}

nb::object FitDiscBound(const ImageIn& image, nb::handle center, double radius) {
  const cv::Mat view = View(image);
  const Eigen::Vector2d c = AsVector2(center, "center");
  std::optional<DiscFit> fit;
  {
    nb::gil_scoped_release release;
    fit = FitReflectionDisc(view, c, radius);
  }
  if (!fit) return nb::none();
  nb::dict out;
  out["center"] = ToNumpy(fit->ellipse.ellipse.center, {2});
  out["semi_major"] = fit->ellipse.ellipse.semi_major;
  out["semi_minor"] = fit->ellipse.ellipse.semi_minor;
  out["angle_rad"] = fit->ellipse.ellipse.angle_rad;
  out["radius"] = fit->circle.circle.radius;
  out["center_covariance"] = MatrixToNumpy(fit->ellipse.covariance.topLeftCorner<2, 2>());
  out["rms_px"] = fit->ellipse.rms_px;
  out["points"] = MatrixToNumpy(fit->points);
  return out;
}

nb::dict CurvesBound(const Camera& cam, nb::handle offset_mm, nb::handle tilt_rad,
                     nb::handle distortion, double camera_radius_mm, int samples) {
  if (samples < 3) throw nb::value_error("samples must be >= 3");
  const MisplacedCamera model(cam, AsMisplacement(offset_mm, tilt_rad), AsRadTan(distortion),
                              camera_radius_mm);
  nb::dict out;
  out["rim"] = MatrixToNumpy(model.RimPixels(samples));
  out["disc"] = MatrixToNumpy(model.DiscPixels(samples));
  out["camera_radius_mm"] = model.camera_radius_mm();
  return out;
}

nb::object ProjectPointsBound(const Camera& cam, nb::handle points, nb::handle offset_mm,
                              nb::handle tilt_rad, nb::handle distortion) {
  const MisplacedCamera model(cam, AsMisplacement(offset_mm, tilt_rad), AsRadTan(distortion));
  const Points p = AsPoints(points, 3, "points");
  const auto rows = p.rows<3>();
  RowMatrixX2d out(p.n, 2);
  {
    nb::gil_scoped_release release;
    for (Eigen::Index i = 0; i < p.n; ++i) {
      Eigen::Vector2d u;
      if (!model.ProjectPoint(rows.row(i).transpose(), &u)) u.setConstant(std::nan(""));
      out.row(i) = u.transpose();
    }
  }
  return nb::cast(RowsToNumpy(out, p.single));
}

nb::object RefineCornersBound(const ImageIn& image, nb::handle predicted, int half_window_px,
                              double max_shift_px) {
  const cv::Mat view = View(image);
  const RowMatrixX2d p = Rows2(predicted, "predicted", true);  // NaN: not imaged
  RowMatrixX2d out;
  {
    nb::gil_scoped_release release;
    out = RefineCorners(view, p, half_window_px, max_shift_px);
  }
  return nb::cast(MatrixToNumpy(out));
}

}  // namespace

void BindCalibAlign(nb::module_& calib) {
  calib.def("_align_observations", &AlignBound, "cam"_a, "rim_points"_a.none(),
            "disc_points"_a.none(), "target_pixels"_a.none(), "target_points"_a.none(),
            "distortion"_a.none(), "camera_radius_mm"_a, "start_offset_mm"_a.none(),
            "start_tilt_rad"_a.none(), "rim_sigma_px"_a, "disc_sigma_px"_a, "target_sigma_px"_a,
            "prior_sigma"_a.none(), "max_iterations"_a, "fit_distortion"_a = false,
            "Joint estimate of the camera's misplacement (calib/alignment.h); use "
            "calib.align_to_target.");
  calib.def("_fit_reflection_disc", &FitDiscBound, "image"_a, "center"_a, "radius"_a,
            "The camera's reflection (calib/reflection_disc.h): a dict, or None.");
  calib.def("_misplaced_curves", &CurvesBound, "cam"_a, "offset_mm"_a.none(), "tilt_rad"_a.none(),
            "distortion"_a.none(), "camera_radius_mm"_a, "samples"_a,
            "The rim and the reflection's edge of a misplaced camera (calib/alignment_model.h).");
  calib.def("_project_misplaced_points", &ProjectPointsBound, "cam"_a, "points"_a,
            "offset_mm"_a.none(), "tilt_rad"_a.none(), "distortion"_a.none(),
            "Pixels of finite points (F, mm) through a misplaced camera; NaN rows where not "
            "imaged.");
  calib.def("_refine_corners", &RefineCornersBound, "image"_a, "predicted"_a, "half_window_px"_a,
            "max_shift_px"_a, "cornerSubPix from predicted corners (calib/target_corners.h).");
}

}  // namespace omnipolar::python
