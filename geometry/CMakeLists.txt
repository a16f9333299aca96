omnipolar_add_library(geometry
  SOURCES camera.cc conic.cc epipolar.cc essential.cc essential_normal_equations.cc five_point.cc
    robust_essential.cc simd_dispatch.cc synthetic_scene.cc
  HEADERS camera.h check.h conic.h epipolar.h essential.h essential_normal_equations.h five_point.h
    lens_distortion.h mirror_models.h robust_essential.h simd_dispatch.h synthetic_scene.h
  DEPS Eigen3::Eigen)

omnipolar_add_test(geometry_test
  SOURCES camera_test.cc camera_distortion_test.cc conic_test.cc epipolar_test.cc essential_test.cc
    essential_normal_equations_test.cc five_point_test.cc lens_distortion_test.cc
    robust_essential_test.cc simd_dispatch_test.cc test_cameras.cc
  DEPS omnipolar::geometry)
# The callers of the SIMD kernels once more on the portable build (geometry/simd_dispatch.h).
omnipolar_add_simd_baseline_test(geometry_test
  FILTER "SimdDispatch.*:EssentialNormalEquations.*:EstimateEssential*")

# The minimal solvers' time per call (bench/, not a test): built with the tests only.
if(BUILD_TESTING)
  add_executable(five_point_bench ${PROJECT_SOURCE_DIR}/bench/five_point_bench.cc)
  target_link_libraries(five_point_bench PRIVATE omnipolar::geometry)
endif()
