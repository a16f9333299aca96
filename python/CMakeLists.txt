# The one extension module omnipolar._core: one bind file per C++ module (or part of one).
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

nanobind_add_module(_core NB_STATIC
  module.cc
  arrays.cc
  camera_objects.cc
  bind_capture.cc
  bind_geometry.cc
  bind_features.cc
  bind_refine.cc
  bind_calib_rim.cc
  bind_calib_model.cc
  bind_calib_detect.cc
  bind_calib_rig.cc
  bind_calib_align.cc)
target_link_libraries(_core PRIVATE omnipolar::geometry omnipolar::capture)
foreach(module pipeline calib)
  if(TARGET omnipolar::${module})
    target_link_libraries(_core PRIVATE omnipolar::${module})
  endif()
endforeach()
install(TARGETS _core LIBRARY DESTINATION omnipolar COMPONENT python)
