# Checkerboard calibration of every model (Ceres) and the exact mirror <-> unified conversion.
list(APPEND calib_sources
  board_pose.cc calibrate.cc calibrate_fit.cc calibrate_init.cc calibrate_scene.cc calibrate_solve.cc
  model_conversion.cc)
list(APPEND calib_headers
  board_pose.h calibrate.h calibrate_fit.h calibrate_init.h calibrate_residual.h calibrate_scene.h calibrate_solve.h
  model_conversion.h)
list(APPEND calib_test_sources
  board_pose_test.cc calibrate_test.cc model_conversion_test.cc)
