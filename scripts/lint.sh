#!/usr/bin/env bash
# The lint the test command runs: ruff (check and format) on the Python, clang-format on the
# C++ (the versions the set-up installs: ruff from requirements.txt, Debian 12's clang-format 14).
# `scripts/lint.sh --fix` rewrites the tree instead of checking it.
set -uo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$repo"
mapfile -t cxx < <(git ls-files '*.cc' '*.h')
status=0
if [ "${1:-}" = "--fix" ]; then
  .venv/bin/ruff check --fix . && .venv/bin/ruff format . && clang-format -i "${cxx[@]}"
  exit
fi
.venv/bin/ruff check --no-fix . || status=1
.venv/bin/ruff format --check . || status=1
clang-format --dry-run --Werror "${cxx[@]}" || status=1
[ $status -eq 0 ] && echo "lint: clean (ruff, clang-format on ${#cxx[@]} C++ files)"
exit $status
