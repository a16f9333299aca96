// Python bindings of the mirror-rim part of calib/ (omnipolar._core.calib). The pure-Python
// face (result classes, argument checks) is python/omnipolar/calib/rim.py.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstring>
#include <opencv2/core/mat.hpp>

#include "arrays.h"
#include "calib/alignment.h"
#include "calib/pattern.h"
#include "calib/rim_fit.h"
#include "calib/rim_synthetic.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;
using ImageIn = nb::ndarray<const std::uint8_t, nb::c_contig, nb::device::cpu>;

// A view of the numpy pixels (no copy); (H, W) or (H, W, 3).
cv::Mat MatView(const ImageIn& image) {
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

nb::dict RimToDict(const RimFit& rim) {
  nb::dict out;
  out["center"] = MatrixToNumpy(rim.circle.circle.center.transpose());
  out["radius"] = rim.circle.circle.radius;
  out["covariance"] = MatrixToNumpy(rim.circle.covariance);
  out["rms_px"] = rim.circle.rms_px;
  out["points"] = MatrixToNumpy(rim.points);
  out["rays_with_edge"] = rim.rays_with_edge;
  if (rim.ellipse) {
    const EllipseFit& e = *rim.ellipse;
    nb::dict ellipse;
    ellipse["center"] = MatrixToNumpy(e.ellipse.center.transpose());
    ellipse["semi_major"] = e.ellipse.semi_major;
    ellipse["semi_minor"] = e.ellipse.semi_minor;
    ellipse["angle_rad"] = e.ellipse.angle_rad;
    ellipse["covariance"] = MatrixToNumpy(e.covariance);
    ellipse["rms_px"] = e.rms_px;
    out["ellipse"] = ellipse;
  }
  return out;
}

nb::object FitRimBound(const ImageIn& image, bool fit_ellipse, nb::object center_guess,
                       std::optional<double> radius_guess, int num_rays, int coarse_size,
                       double band_px, double smoothing_px, int across_px, double min_snr,
                       double inlier_px, double huber_px, double min_inlier_fraction) {
  RimOptions options;
  options.fit_ellipse = fit_ellipse;
  if (!center_guess.is_none()) options.center_guess = AsVector2(center_guess, "center");
  options.radius_guess = radius_guess;
  options.num_rays = num_rays;
  options.coarse_size = coarse_size;
  options.band_px = band_px;
  options.smoothing_px = smoothing_px;
  options.across_px = across_px;
  options.min_snr = min_snr;
  options.inlier_px = inlier_px;
  options.huber_px = huber_px;
  options.min_inlier_fraction = min_inlier_fraction;
  const cv::Mat mat = MatView(image);
  std::optional<RimFit> rim;
  {
    nb::gil_scoped_release release;
    rim = FitRim(mat, options);
  }
  if (!rim) return nb::none();
  return RimToDict(*rim);
}

nb::object RenderRimBound(int width, int height, nb::handle center, double semi_major,
                          double semi_minor, double angle_rad, double blur_px, double noise_grey,
                          double inside_grey, double outside_grey, double vignetting,
                          double reflection_fraction, int wedges, int glare_spots, unsigned seed) {
  if (width < 32 || height < 32) throw nb::value_error("width and height must be >= 32");
  RimImageSpec spec;
  spec.width = width, spec.height = height;
  spec.center = AsVector2(center, "center");
  spec.semi_major = semi_major, spec.semi_minor = semi_minor, spec.angle_rad = angle_rad;
  spec.blur_px = blur_px, spec.noise_grey = noise_grey;
  spec.inside_grey = inside_grey, spec.outside_grey = outside_grey;
  spec.vignetting = vignetting, spec.reflection_fraction = reflection_fraction;
  spec.wedges = wedges, spec.glare_spots = glare_spots, spec.seed = seed;
  cv::Mat image;
  {
    nb::gil_scoped_release release;
    image = RenderRimImage(spec);
  }
  auto* pixels = new std::uint8_t[image.total()];
  std::memcpy(pixels, image.data, image.total());
  nb::capsule owner(pixels, [](void* p) noexcept { delete[] static_cast<std::uint8_t*>(p); });
  const size_t shape[2] = {static_cast<size_t>(height), static_cast<size_t>(width)};
  return nb::cast(nb::ndarray<nb::numpy, std::uint8_t>(pixels, 2, shape, owner));
}

nb::list PolylinesToList(const std::vector<RowMatrixX2d>& lines) {
  nb::list out;
  for (const RowMatrixX2d& line : lines) out.append(MatrixToNumpy(line));
  return out;
}

PatternSpec MakeSpec(const std::vector<double>& elevations_deg,
                     const std::vector<double>& azimuths_deg, int samples) {
  PatternSpec spec;
  spec.elevations_deg = elevations_deg;
  spec.azimuths_deg = azimuths_deg;
  spec.samples = samples;
  return spec;
}

PatternPolylines PatternFor(const Camera& cam, const PatternSpec& spec, nb::handle offset_mm,
                            nb::handle tilt_rad) {
  if (offset_mm.is_none() && tilt_rad.is_none()) return RenderPattern(cam, spec);
  // The misplaced (non-central) camera: directions are projected by the Newton solve.
  Misplacement m;
  if (!offset_mm.is_none()) m.offset_mm = AsVector3(offset_mm, "offset_mm");
  if (!tilt_rad.is_none()) m.tilt_rad = AsVector2(tilt_rad, "tilt_rad");
  return RenderPattern(MisplacedCamera(cam, m), spec);
}

nb::dict PatternToDict(const PatternPolylines& p) {
  nb::dict out;
  out["rim"] = PolylinesToList(p.rim);
  out["elevation_circles"] = PolylinesToList(p.elevation_circles);
  out["azimuth_lines"] = PolylinesToList(p.azimuth_lines);
  out["elevation_of_circle_deg"] = p.elevation_of_circle_deg;
  out["azimuth_of_line_deg"] = p.azimuth_of_line_deg;
  return out;
}

nb::object ImageToNumpy(const cv::Mat& image) {
  auto* pixels = new std::uint8_t[image.total() * image.elemSize()];
  std::memcpy(pixels, image.data, image.total() * image.elemSize());
  nb::capsule owner(pixels, [](void* p) noexcept { delete[] static_cast<std::uint8_t*>(p); });
  const size_t shape[3] = {static_cast<size_t>(image.rows), static_cast<size_t>(image.cols),
                           static_cast<size_t>(image.channels())};
  return nb::cast(
      nb::ndarray<nb::numpy, std::uint8_t>(pixels, image.channels() == 1 ? 2 : 3, shape, owner));
}

nb::dict AlignBound(const Camera& cam, nb::object rim_ellipse, nb::handle feature_pixels,
                    nb::handle feature_directions, double rim_sigma_px, double feature_sigma_px) {
  AlignmentObservations obs;
  if (!rim_ellipse.is_none()) {
    const nb::tuple t = nb::cast<nb::tuple>(rim_ellipse);
    obs.rim = Ellipse{AsVector2(t[0], "rim center"), nb::cast<double>(t[1]), nb::cast<double>(t[2]),
                      nb::cast<double>(t[3])};
  }
  if (!feature_pixels.is_none()) {
    const Points px = AsPoints(feature_pixels, 2, "feature_pixels");
    const Points dirs = AsPoints(feature_directions, 3, "feature_directions");
    if (px.n != dirs.n) {
      throw nb::value_error(("feature_pixels has " + std::to_string(px.n) +
                             " rows but feature_directions " + std::to_string(dirs.n))
                                .c_str());
    }
    obs.feature_pixels = px.rows<2>();
    obs.feature_directions = dirs.rows<3>();
  }
  obs.rim_sigma_px = rim_sigma_px;
  obs.feature_sigma_px = feature_sigma_px;
  AlignmentResult r;
  {
    nb::gil_scoped_release release;
    r = Align(cam, obs);
  }
  nb::dict out;
  out["offset_mm"] = MatrixToNumpy(r.misplacement.offset_mm.transpose());
  out["tilt_rad"] = MatrixToNumpy(r.misplacement.tilt_rad.transpose());
  out["covariance"] = MatrixToNumpy(r.covariance);
  out["rim_rms_px"] = r.rim_rms_px;
  out["feature_rms_px"] = r.feature_rms_px;
  out["usable"] = r.usable;
  out["message"] = r.message;
  out["advice"] = AlignmentAdvice(r);
  return out;
}

nb::object ProjectMisplacedBound(const Camera& cam, nb::handle directions, nb::handle offset_mm,
                                 nb::handle tilt_rad) {
  Misplacement m;
  m.offset_mm = AsVector3(offset_mm, "offset_mm");
  m.tilt_rad = AsVector2(tilt_rad, "tilt_rad");
  const MisplacedCamera misplaced(cam, m);
  const Points d = AsPoints(directions, 3, "directions");
  RowMatrixX2d out(d.n, 2);
  const auto rows = d.rows<3>();
  for (Eigen::Index i = 0; i < d.n; ++i) {
    Eigen::Vector2d u;
    if (!misplaced.ProjectDirection(rows.row(i).transpose().normalized(), &u)) {
      u.setConstant(std::nan(""));
    }
    out.row(i) = u.transpose();
  }
  return nb::cast(RowsToNumpy(out, d.single));
}

}  // namespace

void BindCalibRim(nb::module_& calib) {
  calib.def("_fit_rim", &FitRimBound, "image"_a, "fit_ellipse"_a, "center"_a.none(),
            "radius"_a.none(), "num_rays"_a, "coarse_size"_a, "band_px"_a, "smoothing_px"_a,
            "across_px"_a, "min_snr"_a, "inlier_px"_a, "huber_px"_a, "min_inlier_fraction"_a,
            "Rim fit (calib/rim_fit.h); a dict, or None when no rim is found. Use "
            "omnipolar.calib.fit_rim.");
  calib.def("_render_rim_image", &RenderRimBound, "width"_a, "height"_a, "center"_a, "semi_major"_a,
            "semi_minor"_a, "angle_rad"_a, "blur_px"_a, "noise_grey"_a, "inside_grey"_a,
            "outside_grey"_a, "vignetting"_a, "reflection_fraction"_a, "wedges"_a, "glare_spots"_a,
            "seed"_a,
            "Synthetic rim image (calib/rim_synthetic.h). Use "
            "omnipolar.calib.render_rim_image.");
  calib.def(
      "_render_pattern",
      [](const Camera& cam, const std::vector<double>& elevations_deg,
         const std::vector<double>& azimuths_deg, int samples, nb::object offset_mm,
         nb::object tilt_rad) {
        return PatternToDict(
            PatternFor(cam, MakeSpec(elevations_deg, azimuths_deg, samples), offset_mm, tilt_rad));
      },
      "cam"_a, "elevations_deg"_a, "azimuths_deg"_a, "samples"_a, "offset_mm"_a.none(),
      "tilt_rad"_a.none(), "Fig. 7 pattern polylines (calib/pattern.h); use calib.render_pattern.");
  calib.def(
      "_draw_pattern",
      [](const ImageIn& image, const Camera& cam, const std::vector<double>& elevations_deg,
         const std::vector<double>& azimuths_deg, int samples, nb::object offset_mm,
         nb::object tilt_rad, int thickness) {
        const PatternPolylines p =
            PatternFor(cam, MakeSpec(elevations_deg, azimuths_deg, samples), offset_mm, tilt_rad);
        return ImageToNumpy(DrawPattern(MatView(image), p, thickness));
      },
      "image"_a, "cam"_a, "elevations_deg"_a, "azimuths_deg"_a, "samples"_a, "offset_mm"_a.none(),
      "tilt_rad"_a.none(), "thickness"_a,
      "The pattern drawn over an image (RGB); use calib.draw_pattern.");
  calib.def("_align", &AlignBound, "cam"_a, "rim_ellipse"_a.none(), "feature_pixels"_a.none(),
            "feature_directions"_a.none(), "rim_sigma_px"_a, "feature_sigma_px"_a,
            "Camera-to-mirror alignment (calib/alignment.h); use calib.align.");
  calib.def("_project_misplaced", &ProjectMisplacedBound, "cam"_a, "directions"_a, "offset_mm"_a,
            "tilt_rad"_a,
            "Pixels of scene directions for a camera misplaced against its mirror "
            "(calib/alignment_model.h).");
}

}  // namespace omnipolar::python
