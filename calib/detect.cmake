# Checkerboard inner corners on catadioptric images (OpenCV calib3d, optionally in a mask).
list(APPEND calib_sources board_detect.cc target_corners.cc)
list(APPEND calib_headers board_detect.h target_corners.h)
list(APPEND calib_test_sources board_detect_test.cc)
