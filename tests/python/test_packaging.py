"""The installed artefacts: the CMake package for outside C++ projects, and the demo command."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BUILD = REPO / "build" / "wheel"


def test_find_package_from_an_outside_project(tmp_path):
    # The set-up installs cmake and leaves the wheel's build folder: either missing is a failure.
    assert shutil.which("cmake"), "cmake is not installed: scripts/setup.sh installs it"
    assert (BUILD / "cmake_install.cmake").exists(), f"no build at {BUILD}: run scripts/setup.sh"
    prefix = tmp_path / "prefix"
    subprocess.run(
        ["cmake", "--install", str(BUILD), "--component", "dev", "--prefix", str(prefix)],
        check=True,
        capture_output=True,
    )
    assert (prefix / "lib" / "cmake" / "omnipolar" / "omnipolarConfig.cmake").exists()
    build = tmp_path / "consumer"
    subprocess.run(
        [
            "cmake",
            "-S",
            str(REPO / "tests" / "cmake_consumer"),
            "-B",
            str(build),
            "-G",
            "Ninja",
            f"-DCMAKE_PREFIX_PATH={prefix}",
        ],
        check=True,
        capture_output=True,
    )
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
    out = subprocess.run([str(build / "consumer")], check=True, capture_output=True, text=True)
    u, v = map(float, out.stdout.split())
    # Straight down the axis images at the principal point.
    assert abs(u - 511.5) < 1e-9 and abs(v - 511.5) < 1e-9


def test_demo_writes_figure_and_numbers(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "omnipolar", "demo", "--out", str(tmp_path), "--seed", "3"],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "rotation error" in out.stdout
    png = (tmp_path / "fig8.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    result = json.loads((tmp_path / "fig8.json").read_text())
    # 30 pairs at 0.5 px on a 1300 px focal length: the motion is good to about a degree.
    assert result["rotation_error_deg"] < 1.0
    assert result["translation_direction_error_deg"] < 5.0
    assert len(result["points"]) == 3
    for point in result["points"]:
        assert point["kind"] in {"ellipse", "hyperbola", "parabola"}
        assert point["u2_distance_px"] < 3.0  # noise of 0.5 px on both pixels
        assert len(point["arc_px"]) > 10


def test_help_lists_the_commands():
    out = subprocess.run(
        [sys.executable, "-m", "omnipolar", "--help"],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "demo" in out.stdout
