# capture/: one Backend interface (core), one library per backend, and the registry that lists
# the compiled ones. Hardware backends are options that are ON when their library is found.
omnipolar_add_library(capture_core
  SOURCES backend.cc config.cc device_uri.cc frame.cc status.cc
  HEADERS backend.h config.h device_uri.h frame.h frame_queue.h status.h
  DEPS Threads::Threads)

omnipolar_add_test(capture_core_test
  SOURCES backend_test.cc device_uri_test.cc frame_queue_test.cc
  DEPS omnipolar::capture_core)

add_subdirectory(sim)
# The rest needs OpenCV (replay reads image files). The arm64 check's cross build
# (scripts/cross_check_arm64.sh) has no arm64 OpenCV: it builds the core and sim:// only.
if(NOT TARGET opencv_core)
  return()
endif()
add_subdirectory(replay)
set(capture_backends omnipolar::capture_sim omnipolar::capture_replay)
if(OMNIPOLAR_WITH_ARAVIS)
  add_subdirectory(aravis)
  list(APPEND capture_backends omnipolar::capture_aravis)
endif()
if(OMNIPOLAR_WITH_V4L2)
  add_subdirectory(v4l2)
  list(APPEND capture_backends omnipolar::capture_v4l2)
endif()
if(OMNIPOLAR_WITH_LIBCAMERA)
  add_subdirectory(libcamera)
  list(APPEND capture_backends omnipolar::capture_libcamera)
endif()

omnipolar_add_library(capture
  SOURCES backends.cc
  HEADERS backends.h
  DEPS omnipolar::capture_core ${capture_backends})
target_compile_definitions(omnipolar_capture PRIVATE
  OMNIPOLAR_WITH_ARAVIS=$<BOOL:${OMNIPOLAR_WITH_ARAVIS}>
  OMNIPOLAR_WITH_V4L2=$<BOOL:${OMNIPOLAR_WITH_V4L2}>
  OMNIPOLAR_WITH_LIBCAMERA=$<BOOL:${OMNIPOLAR_WITH_LIBCAMERA}>)
