"""omnipolar.capture against a real GigE Vision peer from Python: Aravis' own fake camera on
127.0.0.1 inside a network namespace this test makes (traffic never leaves it). The client runs
in the namespace too, as a subprocess, because a namespace is per process."""

import json
import os
import shutil
import subprocess
import sys
import time
import uuid

import pytest

FAKE_CAMERA = shutil.which("arv-fake-gv-camera-0.8")
CLIENT = r"""
import json, sys
import numpy as np
from omnipolar import capture
out = {}
with capture.open("aravis://127.0.0.1", width=512, height=512, pixel_format="Mono8",
                  frame_rate_hz=30.0) as cam:
    out["config"] = cam.config
    frames = [cam.next_frame(timeout_ms=3000) for _ in range(5)]
    out["shapes"] = [list(f.array.shape) for f in frames]
    out["complete"] = [f.complete for f in frames]
    out["sequences"] = [f.sequence for f in frames]
    out["views_share"] = bool(np.shares_memory(frames[0].array, frames[0].array))
    out["stats"] = cam.stats()
    out["ramp"] = [int(frames[0].array[0, i]) for i in range(4)]
print(json.dumps(out))
"""


# Only a machine where no network namespace can be made skips. The set-up installs the fake
# camera and iproute2, and the build always has the aravis backend: their absence is a failure.
NO_NAMESPACE = sys.platform != "linux" or os.geteuid() != 0


@pytest.fixture
def namespace():
    name = f"omnipolar-py-{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", name], check=True)
    try:
        subprocess.run(["ip", "netns", "exec", name, "ip", "link", "set", "lo", "up"], check=True)
        yield name
    finally:
        subprocess.run(["ip", "netns", "delete", name], check=False)


@pytest.mark.skipif(NO_NAMESPACE, reason="needs root on Linux to make a network namespace")
def test_frames_from_aravis_fake_camera_through_python(namespace):
    from omnipolar import capture

    assert FAKE_CAMERA, "arv-fake-gv-camera-0.8 is missing (Debian aravis-tools, the set-up's)"
    assert "aravis" in [scheme for scheme, _ in capture.backends()], "no aravis backend built"
    server = subprocess.Popen(
        ["ip", "netns", "exec", namespace, FAKE_CAMERA, "-i", "127.0.0.1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(0.5)  # the fake camera binds its GVCP socket
        done = subprocess.run(
            ["ip", "netns", "exec", namespace, sys.executable, "-c", CLIENT],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        out = json.loads(done.stdout.strip().splitlines()[-1])
    finally:
        server.kill()
        server.wait(timeout=10)
    assert out["config"]["width"] == 512 and out["config"]["pixel_format"] == "Mono8"
    assert out["shapes"] == [[512, 512]] * 5
    assert all(out["complete"])
    assert out["sequences"] == sorted(out["sequences"]) and len(set(out["sequences"])) == 5
    assert out["views_share"]
    assert out["stats"]["completed"] == 5 and out["stats"]["failures"] == 0
    # Aravis' fake camera draws a horizontal ramp: neighbouring pixels differ by one level.
    ramp = out["ramp"]
    assert all((b - a) % 256 == 1 for a, b in zip(ramp, ramp[1:])), ramp
