"""The web ground station's door: a real viser server behind `gcs.web.guard`, real HTTP and websocket
handshakes as a browser makes them. A foreign page (another Origin) and a caller without the run's token are
refused; the page loaded with the token hands the browser a cookie with which it reconnects without it."""

import socket
import urllib.request

import pytest
import viser
import websockets.exceptions
import websockets.sync.client
from sitl_support import free_tcp_port, start, stop

from gcs.web.guard import Guard, guarded_server

TOKEN = "s3cret-token"
VISER_PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def server():
    port = free_tcp_port()
    guard = Guard(TOKEN, loopback_only=True)
    with guarded_server(guard):
        s = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    try:
        yield port, guard
    finally:
        s.stop()


def handshake(port: int, path: str = "/", origin: str | None = None, host: str | None = None, cookie=None):
    """Open a websocket to 127.0.0.1:port as viser's page does (the URL naming `host`, default the address
    itself); 101 or the HTTP status of the refusal."""
    headers = {} if cookie is None else {"Cookie": cookie}
    sock = socket.create_connection(("127.0.0.1", port), timeout=5)
    try:
        with websockets.sync.client.connect(
            f"ws://{host or f'127.0.0.1:{port}'}{path}",
            sock=sock,
            origin=origin,
            additional_headers=headers,
            subprotocols=[VISER_PROTOCOL],
            open_timeout=5,
        ):
            return 101
    except websockets.exceptions.InvalidStatus as error:
        return error.response.status_code
    finally:
        sock.close()


def page_cookie(port: int, query: str) -> str | None:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/{query}", timeout=5) as response:
        assert response.status == 200
        return response.headers.get("Set-Cookie")


def test_a_websocket_from_a_foreign_origin_is_refused_even_with_the_token(server):
    port, guard = server
    before = guard.refused.get("foreign origin", 0)
    assert handshake(port, f"/?token={TOKEN}", origin="http://evil.example") == 403
    assert handshake(port, f"/?token={TOKEN}", origin=None) == 403  # no Origin: not a page of ours either
    assert guard.refused["foreign origin"] == before + 2


def test_a_websocket_without_the_token_is_refused(server):
    port, guard = server
    origin = f"http://127.0.0.1:{port}"
    assert handshake(port, "/", origin=origin) == 403
    assert handshake(port, "/?token=guess", origin=origin) == 403
    assert handshake(port, "/", origin=origin, cookie=f"tidehold_token_{port}=guess") == 403
    assert guard.refused["no token"] >= 3


def test_a_dns_rebound_host_is_refused(server):
    port, _ = server
    rebound = f"attacker.example:{port}"
    assert handshake(port, f"/?token={TOKEN}", origin=f"http://{rebound}", host=rebound) == 403


def test_the_page_with_the_token_sets_a_cookie_that_reconnects_without_it(server):
    port, _ = server
    assert page_cookie(port, "") is None  # no token, no cookie
    cookie = page_cookie(port, f"?token={TOKEN}")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    origin = f"http://127.0.0.1:{port}"
    assert handshake(port, "/", origin=origin, cookie=cookie.split(";")[0]) == 101  # a reconnect
    assert handshake(port, f"/?token={TOKEN}", origin=origin) == 101


def test_the_web_gcs_refuses_to_serve_beyond_loopback_without_a_token():
    process = start("gcs", "web", "--host", "0.0.0.0", "--no-token", "--port", str(free_tcp_port()))
    assert process.wait(30) == 2
    err = stop(process)
    assert "beyond loopback" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


