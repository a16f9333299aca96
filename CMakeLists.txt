cmake_minimum_required(VERSION 3.25)
project(omnipolar VERSION 0.1.0 LANGUAGES CXX)

# One CMake project builds the C++ libraries, their tests and, under scikit-build-core, the
# Python extension. Layers (docs/design.md §1): geometry -> capture, pipeline, calib -> bindings.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
# The static libraries end up inside a Python extension module.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(BUILD_TESTING "Build the C++ tests (GoogleTest)" OFF)
# scikit-build-core sets SKBUILD; a plain CMake build makes the C++ libraries only.
if(DEFINED SKBUILD)
  set(python_default ON)
else()
  set(python_default OFF)
endif()
option(OMNIPOLAR_PYTHON "Build the Python extension module omnipolar._core" ${python_default})

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(OmnipolarHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(Ceres 2.1 REQUIRED)
# Header-only; used privately by capture_replay (the recordings' sidecars), so consumers of the
# installed package do not need it.
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
# Header-only, read by one source of the sim (capture/sim/sim_truth.cc: camera records) and not
# part of any installed header, so the exported targets do not depend on it.
find_package(nlohmann_json 3 REQUIRED)

# Hardware backends: each is ON when its library is found; a missing library turns it off with
# a message, never a broken build.
pkg_check_modules(ARAVIS QUIET IMPORTED_TARGET aravis-0.8)
pkg_check_modules(LIBCAMERA QUIET IMPORTED_TARGET libcamera)
include(CheckIncludeFileCXX)
check_include_file_cxx(linux/videodev2.h HAVE_VIDEODEV2_H)
option(OMNIPOLAR_WITH_ARAVIS "GigE Vision / USB3 Vision backend through Aravis 0.8" ${ARAVIS_FOUND})
option(OMNIPOLAR_WITH_V4L2 "USB camera backend through Video4Linux2" ${HAVE_VIDEODEV2_H})
option(OMNIPOLAR_WITH_LIBCAMERA "libcamera backend" ${LIBCAMERA_FOUND})
foreach(backend ARAVIS LIBCAMERA)
  if(OMNIPOLAR_WITH_${backend} AND NOT ${backend}_FOUND)
    message(WARNING "OMNIPOLAR_WITH_${backend} is ON but its library was not found: turned off")
    set(OMNIPOLAR_WITH_${backend} OFF CACHE BOOL "" FORCE)
  endif()
endforeach()
if(OMNIPOLAR_WITH_V4L2 AND NOT HAVE_VIDEODEV2_H)
  message(WARNING "OMNIPOLAR_WITH_V4L2 is ON but linux/videodev2.h is missing: turned off")
  set(OMNIPOLAR_WITH_V4L2 OFF CACHE BOOL "" FORCE)
endif()
foreach(backend ARAVIS V4L2 LIBCAMERA)
  message(STATUS "  OMNIPOLAR_WITH_${backend} = ${OMNIPOLAR_WITH_${backend}}")
endforeach()
if(BUILD_TESTING)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(geometry)
add_subdirectory(capture)
add_subdirectory(pipeline)
add_subdirectory(calib)

if(OMNIPOLAR_PYTHON)
  add_subdirectory(python)
endif()

include(OmnipolarInstall)
