#!/usr/bin/env bash
# The main job on a fresh machine: set-up, then `omnipolar session` (a two-view session: the
# simulated camera on an emulated GRBL rig unless --camera URI --rig URL name real ones).
# Extra arguments go to the session, e.g. --out DIR --move rail_mm=200,turntable_deg=-10.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$repo/scripts/setup.sh"
cd "$repo"
exec .venv/bin/omnipolar session "$@"
