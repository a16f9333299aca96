# CMake toolchain for the arm64 check (scripts/cross_check_arm64.sh): Debian's cross compiler
# (crossbuild-essential-arm64) and its sysroot /usr/aarch64-linux-gnu; binaries built here run
# through qemu-aarch64 (qemu-user), with no binfmt registration needed.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Packages: Eigen's CMake config is the host's (header-only, the same for every architecture).
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
