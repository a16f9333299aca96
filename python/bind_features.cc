// Python bindings of pipeline/features.h: match_features and annulus_mask (top level of _core).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>

#include "arrays.h"
#include "geometry/check.h"
#include "pipeline/features.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;
using ImageArray = nb::ndarray<const std::uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

// str(obj) (nb::str of a handle wraps it without calling str).
std::string Text(nb::handle obj) {
  // Leaked on purpose: a static nb::object would be released after the interpreter is gone.
  static nb::handle builtin_str =
      nb::object(nb::module_::import_("builtins").attr("str")).release();
  return nb::cast<std::string>(builtin_str(obj));
}

// A numpy image as a cv::Mat over its own memory (no copy); the array must outlive the Mat.
// Only a non-contiguous uint8 (H, W) array is copied (into `keep`).
cv::Mat AsImage(nb::handle obj, const char* name, nb::object* keep) {
  static nb::handle np = nb::module_::import_("numpy").release();
  if (!nb::isinstance(obj, np.attr("ndarray"))) {
    ThrowInvalid(std::string(name) + " must be a numpy uint8 array of shape (H, W), got " +
                 Text(obj.type()));
  }
  const std::string dtype = Text(obj.attr("dtype"));
  const std::string shape = Text(obj.attr("shape"));
  if (dtype != "uint8") ThrowInvalid(std::string(name) + " must have dtype uint8, got " + dtype);
  if (nb::cast<int>(obj.attr("ndim")) != 2) {
    ThrowInvalid(std::string(name) + " must have shape (H, W) (one channel), got " + shape);
  }
  if (nb::cast<size_t>(obj.attr("size")) == 0) {
    ThrowInvalid(std::string(name) + " must not be empty, got shape " + shape);
  }
  ImageArray array;
  if (!nb::try_cast(obj, array, /*convert=*/false)) {
    *keep = np.attr("ascontiguousarray")(obj);
    array = nb::cast<ImageArray>(*keep);
  }
  return cv::Mat(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)), CV_8UC1,
                 const_cast<std::uint8_t*>(array.data()));
}

FeatureOptions::Detector DetectorFromName(const std::string& name) {
  if (name == "akaze") return FeatureOptions::Detector::kAkaze;
  if (name == "sift") return FeatureOptions::Detector::kSift;
  ThrowInvalid("detector must be 'akaze' or 'sift', got '" + name + "'");
}

double RadiansFromDegrees(double degrees, const char* name) {
  if (!std::isfinite(degrees)) {
    std::ostringstream out;
    out << name << " must be finite, got " << degrees;
    ThrowInvalid(out.str());
  }
  return degrees * M_PI / 180.0;
}

nb::dict MatchFeaturesPy(nb::handle image1, nb::handle image2, const Camera& cam1,
                         const Camera& cam2, const std::string& detector, double ratio,
                         int max_features, double reflection_half_angle_deg, double margin_px,
                         int downscale, bool parallel_images) {
  nb::object keep1, keep2;
  const cv::Mat im1 = AsImage(image1, "image1", &keep1);
  const cv::Mat im2 = AsImage(image2, "image2", &keep2);
  FeatureOptions options;
  options.detector = DetectorFromName(detector);
  options.ratio = ratio;
  options.max_features = max_features;
  options.reflection_half_angle_rad =
      RadiansFromDegrees(reflection_half_angle_deg, "reflection_half_angle_deg");
  options.margin_px = margin_px;
  options.downscale = downscale;
  options.parallel_images = parallel_images;
  options.Check();

  Correspondences c;
  double time_ms = 0.0;
  {
    nb::gil_scoped_release release;
    const auto start = std::chrono::steady_clock::now();
    c = MatchFeatures(im1, im2, cam1, cam2, options);
    time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  const size_t n = static_cast<size_t>(c.u1.rows());
  nb::dict out;
  out["u1"] = ToNumpy(c.u1, {n, 2});
  out["u2"] = ToNumpy(c.u2, {n, 2});
  out["x1"] = ToNumpy(c.x1, {n, 3});
  out["x2"] = ToNumpy(c.x2, {n, 3});
  out["distance"] = ToNumpy(c.descriptor_distance, {n});
  out["keypoints1"] = c.keypoints1;
  out["keypoints2"] = c.keypoints2;
  out["time_ms"] = time_ms;
  return out;
}

nb::object AnnulusMaskPy(const Camera& cam, int width, int height, double reflection_half_angle_deg,
                         double margin_px) {
  const double half_angle =
      RadiansFromDegrees(reflection_half_angle_deg, "reflection_half_angle_deg");
  auto* mask = new cv::Mat;
  nb::capsule owner(mask, [](void* p) noexcept { delete static_cast<cv::Mat*>(p); });
  {
    nb::gil_scoped_release release;
    *mask = AnnulusMask(cam, width, height, half_angle, margin_px);
  }
  const size_t shape[2] = {static_cast<size_t>(mask->rows), static_cast<size_t>(mask->cols)};
  return nb::cast(nb::ndarray<nb::numpy, std::uint8_t>(mask->data, 2, shape, owner));
}

}  // namespace

void BindFeatures(nb::module_& m) {
  const FeatureOptions defaults;
  m.def("match_features", &MatchFeaturesPy, "image1"_a, "image2"_a, "cam1"_a, "cam2"_a,
        nb::kw_only(), "detector"_a = "akaze", "ratio"_a = defaults.ratio,
        "max_features"_a = defaults.max_features,
        "reflection_half_angle_deg"_a = defaults.reflection_half_angle_rad * 180.0 / M_PI,
        "margin_px"_a = defaults.margin_px, "downscale"_a = defaults.downscale,
        "parallel_images"_a = defaults.parallel_images,
        "Correspondences between two catadioptric images: features in each mirror annulus "
        "(see annulus_mask), mutual nearest neighbours with Lowe's ratio test, lifted to unit "
        "bearings. image1/image2: (H, W) uint8 arrays. detector: 'akaze' (default) or 'sift'; "
        "downscale: detection on the image reduced by this factor (1..4; pixels returned at "
        "full resolution); parallel_images: detect in the two images on two threads. Returns "
        "dict(u1=(N,2), u2=(N,2), x1=(N,3), x2=(N,3), distance=(N,), "
        "keypoints1=int, keypoints2=int, time_ms=float).");
  m.def("annulus_mask", &AnnulusMaskPy, "cam"_a, "width"_a, "height"_a,
        "reflection_half_angle_deg"_a = defaults.reflection_half_angle_rad * 180.0 / M_PI,
        "margin_px"_a = defaults.margin_px,
        "(height, width) uint8 mask, 255 inside the mirror annulus: within the rim and outside "
        "the camera's own reflection (bearings within reflection_half_angle_deg of the one "
        "seen at the image of the mirror axis), each border pulled in by margin_px.");
  m.def("set_feature_threads", &SetFeatureThreads, "threads"_a,
        "Size OpenCV's pool, which match_features uses, for the whole process; threads <= 0 "
        "sets OpenCV's default (OPENCV_FOR_THREADS_NUM if set, else every core). A process that "
        "runs one pair per core, such as a batch worker, sets 1: Debian's OpenCV (TBB) ignores "
        "OPENCV_FOR_THREADS_NUM until this call.");
  m.def("feature_threads", &FeatureThreads, "The size of OpenCV's pool (see set_feature_threads).");
}

}  // namespace omnipolar::python
