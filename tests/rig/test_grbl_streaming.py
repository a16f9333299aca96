"""Character-counting streaming into GRBL's 128-byte RX buffer, checked by the emulator, which
drops and counts every byte that does not fit (as GRBL's serial interrupt drops them)."""

from __future__ import annotations

import pytest
import serial

from omnipolar.rig import RigLimitError

RX_BUFFER_BYTES = 128


def test_streaming_many_lines_never_overflows_the_rx_buffer(idle_rig, grbl_emulator):
    path = [{"rail_mm": 0.25 * i, "turntable_deg": 0.1 * (i % 50)} for i in range(1, 251)]
    lines_before = len(grbl_emulator.received_lines)
    assert idle_rig.move_through(path, feed_per_min=60000) == len(path)
    final = idle_rig.wait_idle(timeout_s=30)
    assert grbl_emulator.rx_overflow_bytes == 0
    # Several lines were in flight at once (counting, not send-and-wait) but never too many.
    assert 2 * 24 < grbl_emulator.max_rx_fill_bytes <= RX_BUFFER_BYTES - 1
    received = grbl_emulator.received_lines[lines_before:]
    assert [line for line in received if line.startswith("G53")] == [
        f"G53G1X{0.25 * i:.3f}A{0.1 * (i % 50):.3f}F60000" for i in range(1, 251)
    ]
    assert final == {"rail_mm": 62.5, "turntable_deg": 0.0}
    assert grbl_emulator.true_position()["X"] == pytest.approx(62.5)


def test_the_emulator_detects_a_flood_that_ignores_the_buffer(grbl_emulator, wait_for):
    """The negative control: without character counting the buffer overflows, and the
    emulator reports it, so the test above would fail if the driver did not count."""
    port = serial.Serial(grbl_emulator.port, 115200, timeout=0.1)
    try:
        port.write(b"$X\nG4P0.3\n")  # unlock, then keep the parser busy for 0.3 s
        wait_for(lambda: grbl_emulator.received_lines[-1:] == ["G4P0.3"], what="dwell")
        port.write(b"".join(b"G1X%dF6000\n" % i for i in range(40)))  # ~400 bytes at once
        wait_for(lambda: grbl_emulator.rx_overflow_bytes > 0, what="overflow detected")
        assert grbl_emulator.max_rx_fill_bytes == RX_BUFFER_BYTES
    finally:
        port.close()


def test_one_bad_waypoint_refuses_the_whole_path_before_sending(idle_rig, grbl_emulator):
    lines_before = list(grbl_emulator.received_lines)
    path = [{"rail_mm": 10.0}, {"rail_mm": 20.0}, {"rail_mm": 9999.0}]
    with pytest.raises(RigLimitError, match="rail_mm=9999"):
        idle_rig.move_through(path)
    assert grbl_emulator.received_lines == lines_before
    assert idle_rig.position()["rail_mm"] == 0.0


def test_streamed_path_feed_defaults_to_the_slowest_axis_max_rate(idle_rig, grbl_emulator):
    idle_rig.move_through([{"rail_mm": 5.0, "turntable_deg": 5.0}])
    idle_rig.wait_idle(timeout_s=30)
    assert grbl_emulator.received_lines[-1] == "G53G1X5.000A5.000F36000"
