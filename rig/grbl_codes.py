"""Meanings of GRBL 1.1's numeric codes: ``error:N``, ``ALARM:N`` and the ``$N`` settings.

Paraphrased from the GRBL 1.1 interface documentation (doc/csv/*_codes_en_US.csv).
"""

from __future__ import annotations

ERROR_MEANINGS: dict[int, str] = {
    1: "expected command letter: a G-code word had no letter",
    2: "bad number format: a value is missing or malformed",
    3: "invalid statement: '$' system command not recognised or not supported",
    4: "value < 0: negative value where a positive one is expected",
    5: "setting disabled: homing is not enabled ($22)",
    6: "value < 3 usec: step pulse time too short",
    7: "EEPROM read failed: defaults restored",
    8: "not idle: this '$' command needs the Idle state",
    9: "G-code locked out during alarm or jog state",
    10: "soft limits cannot be enabled without homing",
    11: "line overflow: too many characters in the line, it was not executed",
    12: "step rate > 30 kHz: setting exceeds the maximum step rate",
    13: "safety door open",
    14: "line length exceeded: build info or startup line too long for EEPROM",
    15: "travel exceeded: jog target exceeds machine travel, jog ignored",
    16: "invalid jog command: no '=' or a prohibited G-code",
    17: "laser mode requires PWM output",
    20: "unsupported or invalid G-code command",
    21: "modal group violation: two commands of the same modal group",
    22: "undefined feed rate",
    23: "command requires an integer value",
    24: "two commands in the block both need the axis words",
    25: "repeated G-code word in the block",
    26: "no axis words for a command that needs them",
    27: "line number out of range",
    28: "missing a required P or L value word",
    29: "G59.x work coordinate systems are not supported",
    30: "G53 is only allowed in G0 and G1 motion modes",
    31: "axis words found with no command that uses them",
    32: "G2/G3 arc without an axis word in the selected plane",
    33: "motion command target is invalid",
    34: "arc radius value is invalid",
    35: "G2/G3 arc without an offset word in the selected plane",
    36: "unused value words in the block",
    37: "G43.1 offset not on the configured tool length axis",
    38: "tool number greater than the maximum supported",
}

ALARM_MEANINGS: dict[int, str] = {
    1: "hard limit triggered: position likely lost, re-home",
    2: "soft limit: motion target exceeds machine travel, position retained",
    3: "reset while in motion: position likely lost, re-home",
    4: "probe fail: probe not in the expected initial state",
    5: "probe fail: probe did not contact within the programmed travel",
    6: "homing fail: the homing cycle was reset",
    7: "homing fail: safety door opened during homing",
    8: "homing fail: pull-off did not clear the limit switch",
    9: "homing fail: limit switch not found within the search distance",
    10: "homing fail: second switch of a dual axis not found",
}

# Alarms after which the machine position cannot be trusted until the rig is homed again.
# ALARM:2 (soft limit) stops under control and keeps the position; probe alarms stop a probe
# move under control too.
ALARMS_LOSING_POSITION: frozenset[int] = frozenset({1, 3, 6, 7, 8, 9, 10})

# Critical alarms: GRBL prints "[MSG:Reset to continue]" and accepts nothing but a soft reset.
ALARMS_NEEDING_RESET: frozenset[int] = frozenset({1, 2})

# name, unit of each setting; per-axis settings are numbered base + axis index (X=0, Y=1, ...).
SETTING_MEANINGS: dict[int, tuple[str, str]] = {
    0: ("step pulse time", "us"),
    1: ("step idle delay", "ms"),
    2: ("step pulse invert", "mask"),
    3: ("step direction invert", "mask"),
    4: ("invert step enable pin", "bool"),
    5: ("invert limit pins", "bool"),
    6: ("invert probe pin", "bool"),
    10: ("status report options", "mask"),
    11: ("junction deviation", "mm"),
    12: ("arc tolerance", "mm"),
    13: ("report in inches", "bool"),
    20: ("soft limits enable", "bool"),
    21: ("hard limits enable", "bool"),
    22: ("homing cycle enable", "bool"),
    23: ("homing direction invert", "mask"),
    24: ("homing locate feed rate", "mm/min"),
    25: ("homing search seek rate", "mm/min"),
    26: ("homing switch debounce delay", "ms"),
    27: ("homing switch pull-off distance", "mm"),
    30: ("maximum spindle speed", "RPM"),
    31: ("minimum spindle speed", "RPM"),
    32: ("laser-mode enable", "bool"),
}
AXIS_SETTING_BASES: dict[int, tuple[str, str]] = {
    100: ("steps per unit", "steps/unit"),
    110: ("maximum rate", "unit/min"),
    120: ("acceleration", "unit/s^2"),
    130: ("maximum travel", "unit"),
}


def error_meaning(code: int) -> str:
    """The meaning of GRBL ``error:code``, or a note that the code is not in the table."""
    return ERROR_MEANINGS.get(code, f"unknown error code {code}")


def alarm_meaning(code: int) -> str:
    """The meaning of GRBL ``ALARM:code``, or a note that the code is not in the table."""
    return ALARM_MEANINGS.get(code, f"unknown alarm code {code}")


def setting_meaning(number: int) -> tuple[str, str]:
    """(name, unit) of setting ``$number``; per-axis settings name their axis."""
    if number in SETTING_MEANINGS:
        return SETTING_MEANINGS[number]
    base, axis_index = divmod(number, 10)
    if base * 10 in AXIS_SETTING_BASES and axis_index < 6:
        name, unit = AXIS_SETTING_BASES[base * 10]
        return f"{'XYZABC'[axis_index]}-axis {name}", unit
    return f"setting {number}", ""
