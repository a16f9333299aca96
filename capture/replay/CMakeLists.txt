omnipolar_add_library(capture_replay
  SOURCES replay_backend.cc
  HEADERS replay_backend.h
  DEPS omnipolar::capture_core opencv_core opencv_imgcodecs)
