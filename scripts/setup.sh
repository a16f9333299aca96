#!/usr/bin/env bash
# Installs what omnipolar needs on a Debian 12 machine and builds it into .venv/ (with the C++
# tests). Safe to run again: it installs only what is missing and rebuilds incrementally.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$repo"

apt_packages=(
  build-essential cmake ninja-build pkg-config git
  python3 python3-venv python3-dev
  libeigen3-dev libgtest-dev libopencv-dev libceres-dev nlohmann-json3-dev
  libaravis-dev aravis-tools libusb-1.0-0-dev libglib2.0-dev
  libv4l-dev libcamera-dev
  iproute2 util-linux
  clang-format
  chromium
)

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

missing=()
for package in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" ||
    missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
fi

# Debian's own Python, so the venv is the same on every Debian 12 machine.
python=${OMNIPOLAR_PYTHON:-/usr/bin/python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $($python --version)"
  "$python" -m venv .venv
fi
# Debian 12 ships pip 23.0, which lacks --config-settings.
.venv/bin/python -m pip install -q --disable-pip-version-check "pip>=24"
.venv/bin/python -m pip install -q --disable-pip-version-check -r requirements.txt

echo "setup: building omnipolar into .venv (build folder build/wheel)"
.venv/bin/python -m pip install -q --disable-pip-version-check --no-build-isolation --no-deps \
  -C cmake.define.BUILD_TESTING=ON .
