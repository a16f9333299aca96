"""Alignment target files: the documented TOML format, read back exactly, refused with the field
named when wrong, and the sim's built-in target equal to its scene's boards."""

from __future__ import annotations

import numpy as np
import pytest

from omnipolar import calib, capture


def test_the_sim_target_is_its_scenes_boards_inner_corners():
    for scene in ("room", "corridor"):
        target = calib.sim_target(scene)
        boards = capture.sim_boards(scene)
        assert len(target.boards) == len(boards)
        for board, truth in zip(target.boards, boards):
            squares_a, squares_b = truth["squares"]
            assert board.inner_corners == (squares_a - 1, squares_b - 1)
            assert board.square_mm == truth["square_mm"]
            corners = board.corners_mm()
            # Inner corner (c, r) is the scene's grid corner (c + 1, r + 1).
            cols = board.inner_corners[0]
            for k in (0, cols - 1, len(corners) - 1):
                c, r = k % cols, k // cols
                expected = truth["origin_mm"] + truth["square_mm"] * (
                    (c + 1) * truth["axis_a"] + (r + 1) * truth["axis_b"]
                )
                assert np.allclose(corners[k], expected, atol=1e-9), (board.name, k)


def test_a_target_file_round_trips(tmp_path):
    target = calib.AlignmentTarget(
        boards=(
            calib.TargetBoard(
                "bench wall",
                (7, 5),
                30.0,
                np.array([900.0, -105.0, -300.0]),
                np.array([0.0, 1.0, 0.0]),
                np.array([0.0, 0.0, 1.0]),
            ),
        ),
        marks=(calib.TargetMark('ring "1"', np.array([0.0, 850.0, -420.5])),),
        name="bench A",
    )
    path = tmp_path / "target.toml"
    calib.save_target(target, path)
    back = calib.load_target(path)
    assert back.name == "bench A" and back.marks[0].name == 'ring "1"'
    assert np.array_equal(back.points_mm(), target.points_mm())
    assert back.points_mm().shape == (7 * 5 + 1, 3)


def test_the_documented_example_loads(tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text(
        """
format = "omnipolar-alignment-target"
version = 1
name = "bench A, June"

[[board]]
name = "east wall"
inner_corners = [8, 6]
square_mm = 100.0
origin_mm = [4700.0, -200.0, -400.0]
col_axis = [0.0, 1.0, 0.0]
row_axis = [0.0, 0.0, 1.0]

[[mark]]
name = "ring 1, 0 deg"
position_mm = [900.0, 0.0, -350.0]
"""
    )
    target = calib.load_target(path)
    assert target.boards[0].corners_mm()[9].tolist() == [4700.0, -100.0, -300.0]  # (c 1, r 1)
    assert target.marks[0].position_mm.tolist() == [900.0, 0.0, -350.0]


def test_a_pose_moves_the_target_into_the_cameras_frame():
    target = calib.sim_target("room")
    R = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    t = np.array([60.0, 0.0, 0.0])
    moved = target.transformed(R, t)
    assert np.allclose(moved.points_mm(), (target.points_mm() - t) @ R.T)


GOOD = {
    "format": "omnipolar-alignment-target",
    "version": 1,
    "board": [
        {
            "inner_corners": [4, 3],
            "square_mm": 50.0,
            "origin_mm": [1.0, 2.0, 3.0],
            "col_axis": [1.0, 0.0, 0.0],
            "row_axis": [0.0, 1.0, 0.0],
        }
    ],
}


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(version=2), "version 2"),
        (lambda d: d.pop("board"), "at least one"),
        (lambda d: d.update(extra=1), "unknown"),
        (lambda d: d["board"][0].update(inner_corners=[2, 3]), "inner_corners"),
        (lambda d: d["board"][0].update(square_mm=-1.0), "square_mm"),
        (lambda d: d["board"][0].update(col_axis=[1.0, 1.0, 0.0]), "unit"),
        (lambda d: d["board"][0].update(row_axis=[1.0, 0.0, 0.0]), "perpendicular"),
        (lambda d: d["board"][0].update(origin_mm=[1.0, 2.0]), "origin_mm"),
        (lambda d: d["board"][0].pop("square_mm"), "missing"),
    ],
)
def test_a_bad_target_names_the_field(change, message):
    import copy

    data = copy.deepcopy(GOOD)
    change(data)
    with pytest.raises(ValueError, match=message):
        calib.target_from_dict(data, "lab.toml")


def test_a_file_that_is_not_toml_is_a_value_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("format = \n")
    with pytest.raises(ValueError, match="not TOML"):
        calib.load_target(path)
    with pytest.raises(ValueError, match="scene"):
        calib.sim_target("garden")
