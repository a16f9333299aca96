# aravis://: GigE Vision / USB3 Vision through libaravis 0.8 (OMNIPOLAR_WITH_ARAVIS).
omnipolar_add_library(capture_aravis
  SOURCES aravis_backend.cc aravis_negotiation.cc arv_buffer_pool.cc arv_pixel_format.cc
          background_release.cc frame_id_unwrapper.cc glib_object.cc link_watchdog.cc
          stream_session.cc stream_socket.cc
  HEADERS aravis_backend.h aravis_negotiation.h arv_buffer_pool.h arv_pixel_format.h
          background_release.h frame_id_unwrapper.h glib_object.h link_watchdog.h
          stream_session.h stream_socket.h
  DEPS omnipolar::capture_core PkgConfig::ARAVIS Threads::Threads)

# Test peers and tools (not installed): the project's GigE Vision test camera, the network
# namespace and peer-process helpers of the tests, and the benchmark's stream probe.
add_library(omnipolar_capture_aravis_testing STATIC
  testing/test_pattern.cc testing/test_pattern.h
  testing/netns.cc testing/netns.h
  testing/peer_process.cc testing/peer_process.h)
target_include_directories(omnipolar_capture_aravis_testing PUBLIC ${PROJECT_SOURCE_DIR})
# The test camera streams sim renders (capture/sim's SceneRenderer).
target_link_libraries(omnipolar_capture_aravis_testing PUBLIC omnipolar::capture_core
                      omnipolar::capture_sim)
target_compile_options(omnipolar_capture_aravis_testing PRIVATE -Wall -Wextra -Wpedantic)

add_executable(omnipolar_gv_test_camera testing/gv_test_camera.cc)
target_link_libraries(omnipolar_gv_test_camera PRIVATE omnipolar_capture_aravis_testing
                      PkgConfig::ARAVIS)
target_compile_options(omnipolar_gv_test_camera PRIVATE -Wall -Wextra)

add_executable(aravis_stream_probe testing/aravis_stream_probe.cc)
target_link_libraries(aravis_stream_probe PRIVATE omnipolar::capture_aravis)
target_compile_options(aravis_stream_probe PRIVATE -Wall -Wextra)

if(BUILD_TESTING)
  find_program(ARV_FAKE_GV_CAMERA_EXECUTABLE arv-fake-gv-camera-0.8)
  if(NOT ARV_FAKE_GV_CAMERA_EXECUTABLE)
    set(ARV_FAKE_GV_CAMERA_EXECUTABLE "")
  endif()
  omnipolar_add_test(capture_aravis_test
    SOURCES aravis_backend_test.cc aravis_negotiation_test.cc frame_id_unwrapper_test.cc
            link_watchdog_test.cc testing/test_pattern_test.cc
    DEPS omnipolar::capture_aravis omnipolar_capture_aravis_testing)
  add_dependencies(capture_aravis_test omnipolar_gv_test_camera)
  target_compile_definitions(capture_aravis_test PRIVATE
    OMNIPOLAR_GV_TEST_CAMERA="$<TARGET_FILE:omnipolar_gv_test_camera>"
    OMNIPOLAR_ARV_FAKE_GV_CAMERA="${ARV_FAKE_GV_CAMERA_EXECUTABLE}")
endif()
