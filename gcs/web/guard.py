"""Who may open the web ground station: a per-run access token and a same-origin websocket.

Any web page the user visits can ask the browser to open a websocket to http://127.0.0.1:8080, and the page's
websocket is how the web GCS is steered (arm, disarm, targets). So the HTTP server lets a websocket through
only when

* its `Origin` is the page's own (`http://` + the request's `Host`), which a foreign page cannot fake, and
  the `Host` is one the server answers to (on loopback: a loopback name, so a DNS-rebound name is refused);
* it carries the run's token: in the cookie that the page got with the token in its URL (`?token=…`, printed
  at start), or as `?token=…` on the websocket URL itself (scripts). The cookie is HttpOnly and
  SameSite=Strict, so the page keeps working through reconnects and no other site sends it.

Viser has no hook for its HTTP handshake, so `guarded_server` wraps the `websockets` server it starts with a
`process_request` of ours around viser's own (see `guard_request`).
"""

import contextlib
import hmac
import http
import secrets
from collections.abc import Callable
from urllib.parse import parse_qs, urlsplit

import websockets.asyncio.server

__all__ = ["TOKEN_ENV", "Guard", "guarded_server", "new_token"]

TOKEN_ENV = "TIDEHOLD_WEB_TOKEN"  # tidehold-sitl hands its children's token over here (not on a command line)
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})


def new_token() -> str:
    return secrets.token_urlsafe(18)


class Guard:
    """The access rule of one server: its token (None: none needed) and whether it serves loopback only."""

    def __init__(self, token: str | None, loopback_only: bool):
        self.token, self.loopback_only = token, loopback_only
        self.refused: dict[str, int] = {}  # websocket handshakes refused, by reason

    @staticmethod
    def cookie(port: int) -> str:
        return f"tidehold_token_{port}"  # a browser keeps cookies per host, not per port

    def websocket_refusal(self, headers, path: str, port: int) -> str | None:
        """Why this websocket handshake is refused, or None to let it through."""
        host, origin = _single(headers, "Host"), _single(headers, "Origin")
        if host is None or (self.loopback_only and urlsplit(f"//{host}").hostname not in LOOPBACK_NAMES):
            return "host not loopback"
        if origin != f"http://{host}":
            return "foreign origin"
        if self.token is not None and not self._has_token(headers, path, port):
            return "no token"
        return None

    def page_token_given(self, path: str) -> bool:
        return self.token is not None and self._token_in(parse_qs(urlsplit(path).query).get("token", []))

    def _has_token(self, headers, path: str, port: int) -> bool:
        cookies = [
            value
            for header in headers.get_all("Cookie")
            for part in header.split(";")
            for name, _, value in [part.strip().partition("=")]
            if name == self.cookie(port)
        ]
        return self._token_in(cookies) or self.page_token_given(path)

    def _token_in(self, values: list[str]) -> bool:
        return any(hmac.compare_digest(v.encode(), self.token.encode()) for v in values)

    def guard_request(self, inner: Callable | None) -> Callable:
        """A `process_request` that refuses bad websocket handshakes (403) and hands the page its cookie."""

        def process_request(connection, request):
            port = connection.local_address[1]
            if request.headers.get("Upgrade", "").lower() == "websocket":
                reason = self.websocket_refusal(request.headers, request.path, port)
                if reason is not None:
                    self.refused[reason] = self.refused.get(reason, 0) + 1
                    return connection.respond(http.HTTPStatus.FORBIDDEN, f"refused: {reason}\n")
                return None
            response = None if inner is None else inner(connection, request)
            if response is not None and self.page_token_given(request.path):
                response.headers["Set-Cookie"] = (
                    f"{self.cookie(port)}={self.token}; Path=/; HttpOnly; SameSite=Strict"
                )
            return response

        return process_request


def _single(headers, name: str) -> str | None:
    """The value of a header given exactly once (a repeated one is as good as none)."""
    values = headers.get_all(name)
    return values[0] if len(values) == 1 else None


@contextlib.contextmanager
def guarded_server(guard: Guard):
    """While open, every `websockets` server started (viser's, in its own thread) goes through `guard`."""
    original = websockets.asyncio.server.serve

    def serve(handler, *args, process_request=None, **kwargs):
        return original(handler, *args, process_request=guard.guard_request(process_request), **kwargs)

    websockets.asyncio.server.serve = serve
    try:
        yield
    finally:
        websockets.asyncio.server.serve = original
