"""What the emulated GRBL prints: status reports, ``$$``, ``$G``, ``$#``, ``$I``, ``$`` help.

Formats and cadences from the GRBL 1.1h firmware's report.c and config.h: fields in the order
``<State|MPos|Bf|FS|Pn|WCO|Ov|A>``; WCO on the first report after a reset or an offset change,
then every 10th report while idle and every 30th while busy (REPORT_WCO_REFRESH_*_COUNT); Ov
on the report after a WCO, then every 10th idle / 20th busy (REPORT_OVR_REFRESH_*_COUNT).
"""

from __future__ import annotations

from dataclasses import dataclass

from .grbl_gcode import COORDINATE_SLOTS, Coordinates, Modal

HELP = "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]"
BUSY_STATES = ("Run", "Hold", "Jog", "Home", "Door")  # STATE_CYCLE | HOLD | JOG | HOMING | DOOR
WCO_REFRESH_IDLE, WCO_REFRESH_BUSY = 10, 30
OVR_REFRESH_IDLE, OVR_REFRESH_BUSY = 10, 20
INTEGER_SETTINGS = frozenset({0, 1, 2, 3, 4, 5, 6, 10, 13, 20, 21, 22, 23, 26, 32})
RPM_SETTINGS = frozenset({30, 31})  # printed with N_DECIMAL_RPMVALUE = 0


def coordinate(value: float, decimals: int = 3) -> str:
    """printFloat: a '-' for any negative value (even one that rounds to 0), then half up."""
    sign = "-" if value < 0 else ""
    scaled = int(abs(value) * 10**decimals + 0.5)
    whole, fraction = divmod(scaled, 10**decimals)
    return f"{sign}{whole}.{fraction:0{decimals}d}" if decimals else f"{sign}{whole}"


def coordinates(values: list[float] | tuple[float, ...]) -> str:
    return ",".join(coordinate(v) for v in values)


@dataclass
class ReportCounters:
    """sys.report_wco_counter and sys.report_ovr_counter: zero after every reset."""

    wco: int = 0
    ovr: int = 0


@dataclass(frozen=True)
class Machine:
    """What one status report shows."""

    state_text: str  # e.g. "Idle", "Hold:1"
    state: str  # e.g. "Hold"
    machine_position: list[float]
    work_offset: list[float]
    report_mask: int  # $10
    speed_per_min: float
    pins: str  # e.g. "XP"
    planner_blocks_free: int
    rx_bytes_free: int
    accessories: str  # e.g. "SF": spindle on clockwise, flood coolant


def status_report(machine: Machine, counters: ReportCounters) -> str:
    """One ``<...>`` line, advancing ``counters`` as report_realtime_status does."""
    fields = [machine.state_text]
    if machine.report_mask & 1:
        fields.append("MPos:" + coordinates(machine.machine_position))
    else:
        work = [m - o for m, o in zip(machine.machine_position, machine.work_offset, strict=True)]
        fields.append("WPos:" + coordinates(work))
    if machine.report_mask & 2:
        fields.append(f"Bf:{machine.planner_blocks_free},{machine.rx_bytes_free}")
    fields.append(f"FS:{coordinate(machine.speed_per_min, 0)},0")
    if machine.pins:
        fields.append("Pn:" + machine.pins)
    busy = machine.state in BUSY_STATES
    if counters.wco > 0:
        counters.wco -= 1
    else:
        counters.wco = (WCO_REFRESH_BUSY if busy else WCO_REFRESH_IDLE) - 1
        if counters.ovr == 0:
            counters.ovr = 1  # the overrides come on the next report
        fields.append("WCO:" + coordinates(machine.work_offset))
    if counters.ovr > 0:
        counters.ovr -= 1
    else:
        counters.ovr = (OVR_REFRESH_BUSY if busy else OVR_REFRESH_IDLE) - 1
        fields.append("Ov:100,100,100")
        if machine.accessories:
            fields.append("A:" + machine.accessories)
    return f"<{'|'.join(fields)}>"


def settings_lines(settings: dict[int, float]) -> list[str]:
    """``$$``: ``$N=value`` in number order; flags and masks as integers, others 3 decimals."""
    lines = []
    for number in sorted(settings):
        value = settings[number]
        if number in INTEGER_SETTINGS:
            text = f"{int(value)}"
        else:
            text = coordinate(value, 0 if number in RPM_SETTINGS else 3)
        lines.append(f"${number}={text}")
    return lines


def parser_state_line(modal: Modal) -> str:
    """``$G``: ``[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]`` (report_gcode_modes)."""
    motion = f"G{modal.motion:g}"
    return (
        f"[GC:{motion} G{54 + modal.coordinate_system} G{modal.plane} "
        f"G{20 if modal.inches else 21} G{91 if modal.incremental else 90} "
        f"G{93 if modal.inverse_time else 94} {modal.spindle} {modal.coolant} T{modal.tool} "
        f"F{coordinate(modal.feed_per_min, 0)} S{coordinate(modal.spindle_speed, 0)}]"
    )


def parameter_lines(stored: Coordinates, modal: Modal) -> list[str]:
    """``$#``: the stored systems and G28/G30, then G92, the tool length offset and the probe."""
    lines = [f"[{name}:{coordinates(stored.slots[i])}]" for i, name in enumerate(COORDINATE_SLOTS)]
    lines.append(f"[G92:{coordinates(modal.g92_offset)}]")
    lines.append("[TLO:0.000]")
    lines.append(f"[PRB:{coordinates([0.0] * stored.axis_count)}:0]")
    return lines


def build_info_lines(version: str, force_origin: bool, planner_blocks: int, rx_bytes: int):
    """``$I``: version line and compile options (V: variable spindle, Z: force set origin)."""
    flags = "VZ" if force_origin else "V"
    return [
        f"[VER:{version}.20190830:omnipolar emulator]",
        f"[OPT:{flags},{planner_blocks},{rx_bytes}]",
    ]
