"""Who may do what.

- Requests that move the rig or change state (every POST, PUT, DELETE) need
  ``Authorization: Bearer <token>`` when the service has a token, which it must have off
  loopback (Settings refuses to start without one).
- A loopback server without a token is still reachable from any web page a local browser
  opens, so: the Host header must name a loopback host (a DNS-rebound name is refused), and a
  state-changing request that carries an Origin must come from this server's own origin
  (a cross-site form or fetch is refused). JSON bodies must say application/json (FastAPI's
  strict content type), which a cross-site form cannot without a CORS preflight we never grant.
"""

from __future__ import annotations

import hmac
from urllib.parse import urlsplit

from fastapi import Request
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import ServiceError
from .settings import is_loopback

UNSAFE_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


class Unauthorized(ServiceError):
    status_code = 401


class Forbidden(ServiceError):
    status_code = 403


def token_guard(token: str | None):
    """A FastAPI dependency: the bearer token on state-changing requests."""

    def check(request: Request) -> None:
        if token is None or request.method not in UNSAFE_METHODS:
            return
        scheme, _, given = request.headers.get("authorization", "").partition(" ")
        if scheme.lower() != "bearer" or not given:
            raise Unauthorized("this request changes state: send Authorization: Bearer <token>")
        if not hmac.compare_digest(given.strip().encode(), token.encode()):
            raise Unauthorized("the bearer token is not the service's")

    return check


def host_name(host_header: str) -> str:
    """'127.0.0.1:8000' -> '127.0.0.1', '[::1]:8000' -> '::1', 'localhost' -> 'localhost'."""
    if host_header.startswith("["):
        return host_header[1:].partition("]")[0]
    return host_header.rsplit(":", 1)[0] if host_header.count(":") == 1 else host_header


class OriginGuard:
    """ASGI middleware: loopback Host header (when bound to loopback) and same-origin writes."""

    def __init__(self, app: ASGIApp, loopback_only: bool) -> None:
        self.app = app
        self.loopback_only = loopback_only

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        if self.loopback_only and not is_loopback(host_name(host)):
            return await _refuse(scope, send, 421, f"Host {host!r} is not this loopback server")
        origin = headers.get("origin")
        unsafe = scope["type"] == "websocket" or scope.get("method") in UNSAFE_METHODS
        if unsafe and origin and origin != "null":
            parts = urlsplit(origin)
            if parts.netloc != host:
                return await _refuse(
                    scope, send, 403, f"cross-origin request from {origin!r} refused"
                )
        elif unsafe and origin == "null":
            return await _refuse(scope, send, 403, "request from an opaque origin refused")
        await self.app(scope, receive, send)


async def _refuse(scope: Scope, send: Send, status: int, message: str) -> None:
    if scope["type"] == "websocket":
        await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})
        return
    response = JSONResponse({"detail": message}, status_code=status)
    await response(scope, None, send)
