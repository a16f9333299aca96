#!/usr/bin/env bash
# The arm64 check: omnipolar for aarch64 (libcamera's home: the Raspberry Pi and its kin), from
# this x86-64 machine.
#   1. Installs what is missing: Debian's cross toolchain and user-mode emulator
#      (crossbuild-essential-arm64, qemu-user) and the build's tools and headers (cmake,
#      ninja-build, libeigen3-dev, and libgtest-dev for GoogleTest's sources in /usr/src).
#   2. Cross-builds omnipolar::geometry, the capture core with sim:// (the renderer) and the
#      matcher's descriptor kernels, with their gtests (scripts/arm64/CMakeLists.txt), and runs
#      the tests with ctest under `qemu-aarch64 -L /usr/aarch64-linux-gnu` (no binfmt needed).
#   3. Compiles every other tracked C++ file (capture/, pipeline/, calib/, python/, tests/, bench/)
#      for aarch64 with -fsyntax-only, with the flags of a host CMake configure, against the host's
#      headers; the x86-64 configuration headers among them are replaced by the arm64 stand-ins
#      in scripts/arm64/include (scripts/arm64/syntax_check.py).
# The Python bindings need nanobind's headers from .venv: run scripts/setup.sh first.
#
#   scripts/cross_check_arm64.sh [BUILD_DIR]      (default build/arm64; stages are timed)
# Exit status 0 when everything built, every test passed under qemu and every file compiled.
set -uo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=$(realpath -m "${1:-$repo/build/arm64}")
jobs=$(nproc)
start=$SECONDS
stage_start=$SECONDS
stage() {
  echo "arm64: $1 done in $((SECONDS - stage_start)) s"
  stage_start=$SECONDS
}
fail() {
  echo "arm64: $*" >&2
  exit 1
}

packages=(crossbuild-essential-arm64 qemu-user cmake ninja-build libeigen3-dev libgtest-dev python3)
missing=()
for package in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" ||
    missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }
  echo "arm64: installing Debian packages: ${missing[*]}"
  as_root apt-get update -qq || fail "apt-get update failed"
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null || fail "apt-get install ${missing[*]} failed"
fi
stage "packages"
mkdir -p "$build"

# 2. The cross build and its tests under qemu. No compiler cache launcher from the environment:
# the check is timed as CI runs it.
cmake -S "$repo/scripts/arm64" -B "$build/cross" -G Ninja \
  -DCMAKE_TOOLCHAIN_FILE="$repo/scripts/arm64/toolchain.cmake" \
  -DGTEST_SOURCE_DIR=/usr/src/googletest -DCMAKE_EXPORT_COMPILE_COMMANDS=ON >"$build/cross.log" 2>&1 ||
  fail "the cross configure failed: see $build/cross.log"
cmake --build "$build/cross" -j "$jobs" >>"$build/cross.log" 2>&1 ||
  { grep -E "error|FAILED" "$build/cross.log" | head -20 >&2; fail "the cross build failed: see $build/cross.log"; }
readelf -h "$build/cross/geometry/geometry_test" | grep -q "Machine:.*AArch64" ||
  fail "geometry_test is not an aarch64 binary"
stage "cross build (aarch64-linux-gnu-g++, $(grep -c '"file"' "$build/cross/compile_commands.json") files)"
# Left out: the *.simd_baseline re-runs (on aarch64 the essential and renderer kernels have only
# their baseline build, so they would repeat the same tests; DescriptorDistance.* compares the
# NEON Hamming build with the baseline), and SimBackend.*, whose streaming tests wait at most
# 2 s for a 1024 x 1024 frame that an emulated core takes longer to render: they test the
# backend's threads, not arithmetic, and the x86 run covers them.
ctest --test-dir "$build/cross" -j "$jobs" --timeout 600 --output-on-failure \
  -E 'simd_baseline$|^SimBackend\.'
tests_status=$?
stage "tests under qemu-aarch64"

# 3. Every other file, -fsyntax-only, with the flags of a host configure (nothing is built there).
"$repo/.venv/bin/python" -m nanobind --cmake_dir >/dev/null 2>&1 ||
  fail "nanobind is missing from .venv: run scripts/setup.sh first"
env -u CMAKE_CXX_COMPILER_LAUNCHER cmake -S "$repo" -B "$build/host-flags" -G Ninja \
  -DBUILD_TESTING=ON -DOMNIPOLAR_PYTHON=ON -DPython_EXECUTABLE="$repo/.venv/bin/python" \
  -DCMAKE_EXPORT_COMPILE_COMMANDS=ON >"$build/host-flags.log" 2>&1 ||
  fail "the host configure failed: see $build/host-flags.log"
python3 "$repo/scripts/arm64/syntax_check.py" "$build/host-flags/compile_commands.json" "$repo" \
  --skip-from "$build/cross/compile_commands.json" --jobs "$jobs"
syntax_status=$?
stage "syntax check"

echo "arm64: whole check $((SECONDS - start)) s"
[ $tests_status -eq 0 ] || echo "arm64: tests failed under qemu-aarch64" >&2
[ $syntax_status -eq 0 ] || echo "arm64: files failed to compile for aarch64" >&2
[ $tests_status -eq 0 ] && [ $syntax_status -eq 0 ]
