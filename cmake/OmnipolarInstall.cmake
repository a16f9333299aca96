# Installed CMake package: find_package(omnipolar) gives omnipolar::geometry (and later modules).
# Installed under the "dev" component, which the Python wheel leaves out.
include(CMakePackageConfigHelpers)
set(config_dir lib/cmake/omnipolar)
install(EXPORT omnipolarTargets NAMESPACE omnipolar:: DESTINATION ${config_dir} COMPONENT dev)
configure_package_config_file(
  ${CMAKE_CURRENT_LIST_DIR}/omnipolarConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/omnipolarConfig.cmake
  INSTALL_DESTINATION ${config_dir})
write_basic_package_version_file(
  ${CMAKE_CURRENT_BINARY_DIR}/omnipolarConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/omnipolarConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/omnipolarConfigVersion.cmake
        DESTINATION ${config_dir} COMPONENT dev)
