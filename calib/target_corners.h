// Sub-pixel refinement of checkerboard corners from predicted positions (OpenCV cornerSubPix):
// how the alignment follows a target it has already found and labelled, frame after frame,
// at a fraction of a full detection's cost. A prediction must be within about half the window
// of its corner; the window must be smaller than half a square, or it sees the next corner.
//
// Failure: a corner whose refinement moves it more than `max_shift_px`, or lands off the image,
// gets a NaN row. Bad arguments throw std::invalid_argument. Thread-safe.
#pragma once

#include <opencv2/core/mat.hpp>

#include "geometry/camera.h"

namespace omnipolar {

// image: CV_8UC1 or CV_8UC3 (BGR); predicted (N, 2) px; half_window_px in [2, 20].
RowMatrixX2d RefineCorners(const cv::Mat& image, const RowMatrixX2d& predicted, int half_window_px,
                           double max_shift_px);

}  // namespace omnipolar
