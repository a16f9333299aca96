# One library, omnipolar::calib; each part lists its files in its own .cmake file so that the
# parts can grow independently.
set(calib_sources)
set(calib_headers)
set(calib_test_sources)
include(rim.cmake)        # mirror-rim detection and circle / ellipse fit; Fig. 7 pattern, alignment
include(calibrate.cmake)  # checkerboard calibration of every model (Ceres), model conversion
include(detect.cmake)     # checkerboard corners on catadioptric images
include(rig.cmake)        # the rig model from the camera's motions (hand-eye)

if(NOT calib_sources)
  return()  # no part built yet
endif()
omnipolar_add_library(calib
  SOURCES ${calib_sources}
  HEADERS ${calib_headers}
  DEPS omnipolar::geometry opencv_core opencv_imgproc opencv_calib3d Ceres::ceres)
omnipolar_add_test(calib_test
  SOURCES ${calib_test_sources} ../geometry/test_cameras.cc
  DEPS omnipolar::calib omnipolar::capture_sim)
