"""Errors a handler raises and the HTTP status each one means. The app maps every one of them,
and the device and geometry errors below, to a JSON ``{"detail": message}``; nothing a client
sends may end as a 500."""

from __future__ import annotations

from omnipolar.capture import CaptureError
from omnipolar.rig.errors import (
    RigDisconnected,
    RigError,
    RigLimitError,
    RigPositionUnknown,
    RigTimeout,
)


class ServiceError(Exception):
    status_code = 400

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class NotFound(ServiceError):
    status_code = 404


class Conflict(ServiceError):
    """The request is well formed but the state forbids it (no calibration, pair not done)."""

    status_code = 409


class Unprocessable(ServiceError):
    status_code = 422


class TooLarge(ServiceError):
    status_code = 413


class DeviceUnavailable(ServiceError):
    status_code = 503


def http_status_of(error: BaseException) -> int | None:
    """The status for an exception from the devices or the geometry; None: a bug (500)."""
    if isinstance(error, ServiceError):
        return error.status_code
    if isinstance(error, RigPositionUnknown):
        return 409
    if isinstance(error, RigLimitError):
        return 422
    if isinstance(error, (RigDisconnected, RigTimeout)):
        return 503
    if isinstance(error, RigError):
        return 409
    if isinstance(error, CaptureError):
        return 503
    if isinstance(error, ValueError):  # geometry's contract errors, pipeline.PairError
        return 422
    return None
