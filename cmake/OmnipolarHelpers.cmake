# omnipolar_add_library(NAME SOURCES ... DEPS ...)
#   Builds the static library omnipolar_<NAME> with the alias omnipolar::<NAME>, the include root
#   at the repository top (so code says #include "geometry/camera.h"), and exports it.
function(omnipolar_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;HEADERS;DEPS" ${ARGN})
  set(target omnipolar_${name})
  add_library(${target} STATIC ${ARG_SOURCES} ${ARG_HEADERS})
  add_library(omnipolar::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:include/omnipolar>)
  target_link_libraries(${target} PUBLIC ${ARG_DEPS})
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  set_property(GLOBAL APPEND PROPERTY OMNIPOLAR_LIBRARIES ${target})
  install(TARGETS ${target} EXPORT omnipolarTargets COMPONENT dev
          ARCHIVE DESTINATION lib)
  install(FILES ${ARG_HEADERS} DESTINATION include/omnipolar/${name} COMPONENT dev)
endfunction()

# omnipolar_add_test(NAME SOURCES ... DEPS ...): one gtest executable, its cases listed to ctest.
function(omnipolar_add_test name)
  if(NOT BUILD_TESTING)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 30)
endfunction()

# omnipolar_add_simd_baseline_test(TARGET FILTER pattern): one more ctest entry that runs the
# gtest cases of TARGET matching the pattern in one process with OMNIPOLAR_SIMD=baseline, so that
# the portable build of every SIMD kernel (geometry/simd_dispatch.h) runs through its callers'
# tests even on a CPU that would pick a wider one.
function(omnipolar_add_simd_baseline_test target)
  if(NOT BUILD_TESTING)
    return()
  endif()
  cmake_parse_arguments(ARG "" "FILTER" "" ${ARGN})
  add_test(NAME ${target}.simd_baseline COMMAND ${target} --gtest_filter=${ARG_FILTER})
  set_tests_properties(${target}.simd_baseline PROPERTIES ENVIRONMENT OMNIPOLAR_SIMD=baseline)
endfunction()
