# sim://: the synthetic catadioptric camera. The renderer (scene, scene_renderer, worker_pool)
# does not depend on the backend; sim_backend wraps it in the capture state machine.
omnipolar_add_library(capture_sim
  SOURCES scene.cc scene_renderer.cc sim_backend.cc worker_pool.cc
          sim_truth.cc mirror_optics.cc noncentral_renderer.cc sensor_noise.cc
  HEADERS scene.h scene_renderer.h sim_backend.h worker_pool.h
          sim_truth.h mirror_optics.h noncentral_renderer.h sensor_noise.h
  DEPS omnipolar::capture_core omnipolar::geometry Threads::Threads)
# The camera record's JSON (sim://?camera=FILE) is read in this one file only.
set_source_files_properties(sim_truth.cc PROPERTIES INCLUDE_DIRECTORIES
  "$<TARGET_PROPERTY:nlohmann_json::nlohmann_json,INTERFACE_INCLUDE_DIRECTORIES>")
# The pixel kernel only vectorises when GCC may evaluate both arms of a select, a division
# included (-fno-trapping-math: the renderer never reads the floating-point exception flags);
# no contraction into FMA, so that its SSE2, AVX2 and AVX-512 builds give the same bytes. The
# results stay IEEE-exact: this is not -ffast-math.
set_source_files_properties(scene_renderer.cc noncentral_renderer.cc PROPERTIES
  COMPILE_OPTIONS "-fno-trapping-math;-ffp-contract=off")

omnipolar_add_test(capture_sim_test
  SOURCES scene_test.cc scene_renderer_test.cc sim_backend_test.cc worker_pool_test.cc
          noncentral_renderer_test.cc sim_truth_test.cc
  DEPS omnipolar::capture_sim)
# The renderer once more on its portable build (geometry/simd_dispatch.h).
omnipolar_add_simd_baseline_test(capture_sim_test FILTER "SceneRenderer.*:*EveryModel*")

# The renderer's frame rate beside OpenCV's cv::remap doing the same per-pixel lookup
# (bench/sim_render_bench.cc); built with the tests, not installed (nor where OpenCV is not
# found, as in the arm64 check's cross build, scripts/cross_check_arm64.sh).
if(BUILD_TESTING AND TARGET opencv_core)
  add_executable(sim_render_bench ${PROJECT_SOURCE_DIR}/bench/sim_render_bench.cc)
  target_link_libraries(sim_render_bench PRIVATE omnipolar::capture_sim opencv_core opencv_imgproc)
  target_compile_options(sim_render_bench PRIVATE -Wall -Wextra)
endif()
