// Python bindings of calib/board_detect.h (omnipolar._core.calib): checkerboard corners.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <opencv2/core/mat.hpp>
#include <string>

#include "arrays.h"
#include "calib/board_detect.h"

namespace omnipolar::python {
namespace {

using namespace nb::literals;
using ImageIn = nb::ndarray<const std::uint8_t, nb::c_contig, nb::device::cpu>;

std::string ShapeText(const ImageIn& a) {
  std::string text = "(";
  for (size_t i = 0; i < a.ndim(); ++i) text += (i ? ", " : "") + std::to_string(a.shape(i));
  return text + (a.ndim() == 1 ? ",)" : ")");
}

cv::Mat ImageView(const ImageIn& image) {
  const int rows = image.ndim() >= 2 ? static_cast<int>(image.shape(0)) : 0;
  const int cols = image.ndim() >= 2 ? static_cast<int>(image.shape(1)) : 0;
  if (image.ndim() == 2) {
    return cv::Mat(rows, cols, CV_8UC1, const_cast<std::uint8_t*>(image.data()));
  }
  if (image.ndim() == 3 && image.shape(2) == 3) {
    return cv::Mat(rows, cols, CV_8UC3, const_cast<std::uint8_t*>(image.data()));
  }
  throw nb::value_error(
      ("image must be uint8 (H, W) or (H, W, 3), got shape " + ShapeText(image)).c_str());
}

cv::Size PatternSize(nb::handle pattern_size) {
  if (!nb::isinstance<nb::sequence>(pattern_size) || nb::isinstance<nb::str>(pattern_size) ||
      nb::len(pattern_size) != 2) {
    throw nb::value_error(("pattern_size must be (cols, rows) inner corners, got " +
                           std::string(nb::str(nb::repr(pattern_size)).c_str()))
                              .c_str());
  }
  return cv::Size(nb::cast<int>(pattern_size[0]), nb::cast<int>(pattern_size[1]));
}

BoardCorners Detect(const ImageIn& image, nb::handle pattern_size, std::optional<ImageIn> mask,
                    bool exhaustive, bool refine_subpix = true, bool classic_only = false) {
  const cv::Mat view = ImageView(image);
  cv::Mat mask_view;
  if (mask) {
    if (mask->ndim() != 2 || static_cast<int>(mask->shape(0)) != view.rows ||
        static_cast<int>(mask->shape(1)) != view.cols) {
      throw nb::value_error(("mask must be uint8 (" + std::to_string(view.rows) + ", " +
                             std::to_string(view.cols) + ") like the image, got shape " +
                             ShapeText(*mask))
                                .c_str());
    }
    mask_view = cv::Mat(view.rows, view.cols, CV_8UC1, const_cast<std::uint8_t*>(mask->data()));
  }
  const cv::Size size = PatternSize(pattern_size);
  BoardDetectOptions options;
  options.sector_based_exhaustive = exhaustive;
  options.refine_subpix = refine_subpix;
  if (classic_only) options.sector_based = options.sector_based_exhaustive = false;
  nb::gil_scoped_release release;
  return DetectBoardCorners(view, size, mask_view, options);
}

nb::object CornersOrNone(const BoardCorners& found) {
  if (!found.found) return nb::none();
  return nb::cast(MatrixToNumpy(found.corners_px));
}

}  // namespace

void BindCalibDetect(nb::module_& calib) {
  calib.def(
      "detect_corners",
      [](const ImageIn& image, nb::handle pattern_size, std::optional<ImageIn> mask,
         bool exhaustive) { return CornersOrNone(Detect(image, pattern_size, mask, exhaustive)); },
      "image"_a, "pattern_size"_a, nb::kw_only(), "mask"_a = nb::none(), "exhaustive"_a = true,
      "Checkerboard inner corners: (cols * rows, 2) float64 pixels (u = column, v = row) in "
      "row-major board order (row r, column c at r * cols + c), or None when no board is found. "
      "image: uint8 (H, W), or (H, W, 3) taken as BGR. pattern_size: (cols, rows) inner "
      "corners. mask: uint8 (H, W), nonzero where the board may be (e.g. annulus_mask). "
      "Detectors tried in turn: OpenCV's sector-based one, its exhaustive search (skipped with "
      "exhaustive=False: ~4x faster on failure), the classic one refined by cornerSubPix.");
  calib.def(
      "_detect_board",
      [](const ImageIn& image, nb::handle pattern_size, std::optional<ImageIn> mask,
         bool exhaustive, bool refine_subpix, bool classic_only) {
        const BoardCorners found =
            Detect(image, pattern_size, mask, exhaustive, refine_subpix, classic_only);
        nb::dict out;
        out["found"] = found.found;
        out["corners"] = CornersOrNone(found);
        out["method"] = found.method;
        out["reason"] = found.reason;
        return out;
      },
      "image"_a, "pattern_size"_a, "mask"_a = nb::none(), "exhaustive"_a = true,
      "refine_subpix"_a = true, "classic_only"_a = false,
      "detect_corners with the detector's report: dict(found, corners, method, reason); "
      "refine_subpix=False keeps the detectors' own corners, classic_only=True runs the "
      "classic detector alone (for comparisons).");
}

}  // namespace omnipolar::python
