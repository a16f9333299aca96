#!/usr/bin/env bash
# Every test on a fresh machine: set-up, then the C++ tests (ctest) and the Python tests (pytest).
# Extra arguments go to pytest.
set -uo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$repo/scripts/setup.sh" || exit 1
cd "$repo"

ctest --test-dir build/wheel --output-on-failure --timeout 120 -j2
cxx_status=$?

.venv/bin/python -m pytest "$@"
py_status=$?

[ $cxx_status -eq 0 ] || echo "test.sh: the C++ tests failed (exit $cxx_status)" >&2
[ $cxx_status -eq 0 ] && [ $py_status -eq 0 ]
