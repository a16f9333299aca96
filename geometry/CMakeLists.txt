omnipolar_add_library(geometry
  SOURCES camera.cc conic.cc epipolar.cc essential.cc robust_essential.cc synthetic_scene.cc
  HEADERS camera.h check.h conic.h epipolar.h essential.h mirror_models.h robust_essential.h
    synthetic_scene.h
  DEPS Eigen3::Eigen)

omnipolar_add_test(geometry_test
  SOURCES camera_test.cc conic_test.cc epipolar_test.cc essential_test.cc robust_essential_test.cc
    test_cameras.cc
  DEPS omnipolar::geometry)
