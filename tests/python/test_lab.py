"""omnipolar.app.lab: the sim camera renders each shot from the pose the emulated rig reports."""

from __future__ import annotations

import numpy as np
import pytest

from omnipolar.app.lab import open_lab


def test_each_shot_is_rendered_at_the_pose_the_rig_reports():
    with open_lab() as lab:
        lab.home()
        shots = []
        for target in (
            {"rail_mm": 100.0, "turntable_deg": 10.0},
            {"rail_mm": 250.0, "turntable_deg": 25.0},
        ):
            assert lab.move(**target) == pytest.approx(target, abs=1e-3)
            shots.append(lab.capture())
            R_bc, F = lab.model.camera_pose(shots[-1].position)
            seen = lab._device.frame_pose(shots[-1].sequence)
            # The sim renders frames ahead of their timestamps: a shot must still be the
            # frame rendered after the move (this failed before frame_pose was checked).
            np.testing.assert_allclose(seen[0], R_bc.T, atol=1e-12)
            np.testing.assert_allclose(seen[1], F, atol=1e-9)
        R, t = lab.rig_motion(shots[0].position, shots[1].position)
        angle = np.degrees(np.arccos((np.trace(R) - 1) / 2))
        assert angle == pytest.approx(15.0, abs=1e-6)
        assert not np.array_equal(shots[0].image, shots[1].image)


def test_a_move_outside_the_rail_is_refused_and_loses_nothing():
    from omnipolar.rig.errors import RigLimitError

    with open_lab() as lab:
        lab.home()
        with pytest.raises(RigLimitError, match="soft limits"):
            lab.move(rail_mm=5000.0)
        assert lab.position() == pytest.approx({"rail_mm": 0.0, "turntable_deg": 0.0})


def test_the_sim_renders_its_own_rig_while_the_lab_reports_the_believed_one(tmp_path):
    from sweep_helpers import misplaced_rig_toml

    from omnipolar.app.lab import SIM_URI
    from omnipolar.rig.model import RigModel

    truth_file = tmp_path / "truth.toml"
    truth_file.write_text(misplaced_rig_toml())
    truth = RigModel.from_toml(misplaced_rig_toml())
    with open_lab(f"{SIM_URI}&rig_model={truth_file}") as lab:
        lab.home()
        lab.move(rail_mm=100.0, turntable_deg=20.0)
        shot = lab.capture()
        seen = lab._device.frame_pose(shot.sequence)
        R_truth, F_truth = truth.camera_pose(shot.position)
        np.testing.assert_allclose(seen[0], R_truth.T, atol=1e-12)  # rendered from the truth
        np.testing.assert_allclose(seen[1], F_truth, atol=1e-9)
        R_believed, F_believed = lab.model.camera_pose(shot.position)  # the default model
        assert np.linalg.norm(F_believed - F_truth) > 10.0  # 60 mm against 73 mm off the axis
        assert lab.camera_uri.endswith(f"rig_model={truth_file}")


def test_the_rig_model_parameter_is_taken_off_the_sim_uri():
    from omnipolar.app.lab import split_sim_rig_model

    assert split_sim_rig_model("sim://?scene=room&rig_model=/a/b%20c.toml&noise=1") == (
        "sim://?scene=room&noise=1",
        "/a/b c.toml",
    )
    assert split_sim_rig_model("sim://?rig_model=x.toml") == ("sim://", "x.toml")
    assert split_sim_rig_model("replay:///data?rig_model=x") == ("replay:///data?rig_model=x", None)
    with pytest.raises(ValueError, match="rig_model needs a file"):
        split_sim_rig_model("sim://?rig_model=")


@pytest.mark.parametrize("command", ["session", "serve", "sweep"])
def test_a_bad_rig_model_file_is_a_usage_error(tmp_path, command):
    import subprocess
    import sys

    bad = tmp_path / "rig.toml"
    bad.write_text("[[joint]]\nname = 'rail_mm'\ntype = 'sliding'\n")
    extra = {"sweep": ["--out", str(tmp_path / "s"), "--rail", "0", "--turntable", "0"]}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnipolar",
            command,
            "--rig-model",
            str(bad),
            *extra.get(command, []),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2, run.stderr
    assert "type must be 'prismatic' or 'revolute'" in run.stderr
