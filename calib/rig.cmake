# The rig model of a rail + turntable bench from the camera's motions (hand-eye, Ceres).
list(APPEND calib_sources rig_model_fit.cc)
list(APPEND calib_headers rig_model_fit.h)
list(APPEND calib_test_sources rig_model_fit_test.cc)
