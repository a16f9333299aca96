#!/usr/bin/env bash
# The benchmarks' own set-up: the project (scripts/setup.sh) and the peers they compare with,
# which are not project dependencies.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$repo/scripts/setup.sh"
"$repo/.venv/bin/python" -m pip install -q --disable-pip-version-check poselib==2.0.5 \
  opencv-contrib-python-headless==4.10.0.84  # cv2.findEssentialMat (USAC), cv2.omnidir, HoughCircles
