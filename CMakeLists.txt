cmake_minimum_required(VERSION 3.25)
project(omnipolar VERSION 0.1.0 LANGUAGES CXX)

# One CMake project builds the C++ libraries, their tests and, under scikit-build-core, the
# Python extension. Layers (DESIGN.md §1): geometry -> capture, calib -> bindings.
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
if(BUILD_TESTING)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(geometry)

if(OMNIPOLAR_PYTHON)
  add_subdirectory(python)
endif()

include(OmnipolarInstall)
