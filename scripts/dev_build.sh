#!/usr/bin/env bash
# Builds omnipolar into a private build folder and lays out an importable package beside it,
# without touching .venv's installed copy:   eval "$(scripts/dev_build.sh build/mine)"
# then `python -m pytest tests/...` imports the fresh build (PYTHONPATH first on sys.path).
# Used by developers working in parallel, each with their own build folder.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=$(realpath -m "${1:?usage: dev_build.sh BUILD_DIR [ninja targets...]}")
shift
if [ ! -f "$build/build.ninja" ]; then
  cmake -S "$repo" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=ON \
    -DOMNIPOLAR_PYTHON=ON -DPython_EXECUTABLE="$repo/.venv/bin/python" >&2
fi
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then
  set -- --target "$@"  # bare names are targets
fi
cmake --build "$build" "$@" >&2
pkg="$build/pkg/omnipolar"
rm -rf "$build/pkg"
mkdir -p "$pkg"
for entry in "$repo"/python/omnipolar/*; do ln -s "$entry" "$pkg/"; done
ln -s "$repo/rig" "$pkg/rig"
[ -d "$repo/service" ] && ln -s "$repo/service" "$pkg/service"
ln -s "$(ls "$build"/python/_core*.so)" "$pkg/"
echo "export PYTHONPATH=$build/pkg"
