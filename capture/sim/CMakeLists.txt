omnipolar_add_library(capture_sim
  SOURCES sim_backend.cc
  HEADERS sim_backend.h
  DEPS omnipolar::capture_core omnipolar::geometry)
