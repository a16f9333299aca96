omnipolar_add_library(capture_replay
  SOURCES frame_files.cc replay_backend.cc
  HEADERS frame_files.h replay_backend.h
  DEPS omnipolar::capture_core opencv_core opencv_imgproc opencv_imgcodecs)
# Private and header-only: kept out of the installed package's link interface.
target_link_libraries(omnipolar_capture_replay PRIVATE
  $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)

omnipolar_add_test(capture_replay_test
  SOURCES replay_test.cc
  DEPS omnipolar::capture)
