#!/usr/bin/env bash
# Every test on a fresh machine: set-up, then the lint (ruff, clang-format), the C++ tests
# (ctest) and the Python tests (pytest, one worker per core, a test file to a worker so that its
# module fixtures are built once). Extra arguments go to pytest (e.g. -n 0 for one process).
# OMNIPOLAR_TEST_REPORTS=DIR writes JUnit reports there (ctest.xml, pytest.xml), as
# scripts/stress_tests.sh does.
set -uo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$repo/scripts/setup.sh" || exit 1
cd "$repo"

"$repo/scripts/lint.sh"
lint_status=$?

ctest_args=() pytest_args=()
if [ -n "${OMNIPOLAR_TEST_REPORTS:-}" ]; then
  mkdir -p "$OMNIPOLAR_TEST_REPORTS"
  ctest_args=(--output-junit "$(realpath "$OMNIPOLAR_TEST_REPORTS")/ctest.xml")
  pytest_args=(--junitxml "$OMNIPOLAR_TEST_REPORTS/pytest.xml")
fi

ctest --test-dir build/wheel --output-on-failure --timeout 120 -j2 "${ctest_args[@]}"
cxx_status=$?

.venv/bin/python -m pytest -n auto --dist loadfile "${pytest_args[@]}" "$@"
py_status=$?

[ $lint_status -eq 0 ] || echo "test.sh: the lint failed (exit $lint_status)" >&2
[ $cxx_status -eq 0 ] || echo "test.sh: the C++ tests failed (exit $cxx_status)" >&2
[ $lint_status -eq 0 ] && [ $cxx_status -eq 0 ] && [ $py_status -eq 0 ]
