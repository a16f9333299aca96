"""The rig's exception hierarchy, rooted in ``RigError(OSError)`` like pyserial's.

Every failure of the serial rig is one of these; the message names what was expected and
what came. A caller that only cares "did the rig do it" catches ``RigError``.
"""

from __future__ import annotations


class RigError(OSError):
    """Base class of every rig failure."""


class RigDisconnected(RigError):
    """The port could not be opened, or it vanished (cable pulled, device gone, pty closed)."""


class RigTimeout(RigError, TimeoutError):
    """A bounded wait ran out: no reply, no status report, or still moving at the deadline."""


class RigAlarm(RigError):
    """The controller raised an alarm or reset itself; motion stopped and may have lost position.

    ``code`` is the controller's alarm number (GRBL ``ALARM:N``, Pelco-D alarm bits), or
    ``None`` when the controller reset itself without one.
    """

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        self.code = code


class RigProtocolError(RigError):
    """A reply could not be parsed, failed its checksum, or the controller refused a command.

    ``code`` is the controller's error number when it sent one (GRBL ``error:N``).
    """

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        self.code = code


class RigLimitError(RigError):
    """A move was refused because its target lies outside the soft limits (nothing was sent)."""


class RigPositionUnknown(RigLimitError):
    """A move was refused because the position is unknown: home the rig, or confirm it first.

    A subclass of ``RigLimitError``: without a known position no limit can be checked.
    """
