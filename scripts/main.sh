#!/usr/bin/env bash
# The main job on a fresh machine: set-up, then `omnipolar demo` (the paper's Fig. 8 on a
# synthetic scene). Extra arguments go to the demo, e.g. --out DIR --seed N.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$repo/scripts/setup.sh"
cd "$repo"
exec .venv/bin/omnipolar demo "$@"
