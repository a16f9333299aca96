# One library, omnipolar::pipeline; each part lists its files in its own .cmake file so that the
# parts can grow independently.
set(pipeline_sources)
set(pipeline_headers)
set(pipeline_test_sources)
include(features.cmake)  # correspondences on catadioptric images (OpenCV features2d)
include(refine.cmake)    # motion refinement with its covariance (Ceres)

if(NOT pipeline_sources)
  return()  # no part built yet
endif()
omnipolar_add_library(pipeline
  SOURCES ${pipeline_sources}
  HEADERS ${pipeline_headers}
  DEPS omnipolar::geometry opencv_core opencv_imgproc opencv_features2d Ceres::ceres)
omnipolar_add_test(pipeline_test
  SOURCES ${pipeline_test_sources} ../geometry/test_cameras.cc
  DEPS omnipolar::pipeline omnipolar::capture_sim)
# The matcher and its kernels once more on the portable builds (geometry/simd_dispatch.h).
omnipolar_add_simd_baseline_test(pipeline_test
  FILTER "DescriptorDistance.*:MutualRatioMatches.*:*MatchFeatures*")

# The descriptor kernels' time per pair beside cv::batchDistance (bench/, not a test).
if(BUILD_TESTING)
  add_executable(descriptor_distance_bench ${PROJECT_SOURCE_DIR}/bench/descriptor_distance_bench.cc)
  target_link_libraries(descriptor_distance_bench PRIVATE omnipolar::pipeline)
  target_compile_options(descriptor_distance_bench PRIVATE -Wall -Wextra)
endif()
