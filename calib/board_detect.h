// Checkerboard inner corners in a catadioptric image (OpenCV calib3d), in row-major board order.
//
// Boards seen in a curved mirror are small, curved and often close to the rim, so one detector
// is not enough: the sector-based detector (findChessboardCornersSB, robust to the curvature)
// runs first, then its exhaustive variant (with OpenCV's accuracy fit), then the classic quad
// detector (findChessboardCorners). The plain sector-based and the classic corners are refined
// by cornerSubPix with a window sized from the corner spacing.
// A mask (e.g. the mirror annulus) crops the search to its bounding box and paints the pixels it
// excludes with the median grey of the rest, so that the rim, the housing and the camera's own
// reflection cannot offer false squares; a detection with a corner outside the mask is refused.
//
// Order: pattern_size = (cols, rows) inner corners; corner (row r, column c) is row r * cols + c
// of the result, as OpenCV orders them. Which of the board's corners comes first is OpenCV's
// choice: for calibration any labelling consistent with the grid is a rigid motion of the
// planar board (a flip of its labels is a half turn about an axis in its plane).
//
// Failure: found = false with the reason (no board, or a corner outside the mask); bad image,
// mask or pattern size throw std::invalid_argument. Thread-safe; one call uses OpenCV's threads.
#pragma once

#include <opencv2/core/mat.hpp>
#include <string>

#include "geometry/camera.h"

namespace omnipolar {

struct BoardDetectOptions {
  bool sector_based = true;             // findChessboardCornersSB, normalised image
  bool sector_based_exhaustive = true;  // ... with the exhaustive search (~4x slower)
  bool classic = true;                  // findChessboardCorners + cornerSubPix
  bool refine_subpix = true;  // cornerSubPix after the plain sector-based and classic ones
  // cornerSubPix's half window is this fraction of the smallest distance between neighbouring
  // corners (a window larger than half a square would see the next corner), clamped to
  // [2, max_subpix_half_window_px].
  double subpix_window_fraction = 0.35;
  int max_subpix_half_window_px = 10;
  int mask_margin_px = 8;  // the crop round the mask's bounding box
  void Check() const;      // throws std::invalid_argument naming the bad option
};

struct BoardCorners {
  bool found = false;
  RowMatrixX2d corners_px;  // (cols * rows, 2) u = column, v = row, when found
  std::string method;       // "sector-based", "sector-based exhaustive" or "classic"
  std::string reason;       // why not, when !found
};

// image: CV_8UC1, or CV_8UC3 taken as BGR. pattern_size: inner corners (cols, rows), each >= 3.
// mask: empty, or CV_8UC1 of the image's size, nonzero where the board may be.
BoardCorners DetectBoardCorners(const cv::Mat& image, cv::Size pattern_size,
                                const cv::Mat& mask = cv::Mat(),
                                const BoardDetectOptions& options = {});

}  // namespace omnipolar
