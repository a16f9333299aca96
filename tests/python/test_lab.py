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
