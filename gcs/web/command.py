"""`tidehold-gcs web`: its options, and serving the page until Ctrl-C.

The page lives in `gcs.web.app`; it is imported only when the page is served, because viser takes a second to
import and the other `tidehold-gcs` subcommands should not pay for it.
"""

import argparse
import os
import signal
import sys

from sim.wire.bus import BusError, add_zenoh_arguments, endpoints_from_args, open_session
from sim.wire.ports import GCS, WEB_HTTP, is_loopback
from sim.wire.signing import key_from_args

__all__ = ["add_web_arguments", "serve"]


def add_web_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `tidehold-gcs web` (with the Zenoh options of every process)."""
    p.add_argument("--host", default="127.0.0.1", help="HTTP address to serve on (default loopback only)")
    p.add_argument(
        "--no-token",
        action="store_true",
        help="serve the page without the per-run access token (loopback only; the Origin check stays)",
    )
    p.add_argument("--port", type=int, default=None, help=f"HTTP port (default {WEB_HTTP.default_text})")
    p.add_argument("--mavlink-host", default="127.0.0.1", help="UDP address to hear autopilots on")
    p.add_argument(
        "--mavlink-port",
        type=int,
        default=None,
        help=f"UDP port where autopilots stream MAVLink (default {GCS.default_text})",
    )
    add_zenoh_arguments(p)


def serve(args: argparse.Namespace) -> int:
    """Serve the web GCS until Ctrl-C or SIGTERM; 1 when its session or sockets cannot open."""
    import viser

    from gcs.client import VehicleLink
    from gcs.web.app import WebGcs
    from gcs.web.feed import BusFeed
    from gcs.web.guard import TOKEN_ENV, Guard, guarded_server, new_token

    loopback = is_loopback(args.host)
    if args.no_token and not loopback:
        print(f"tidehold-gcs: --host {args.host} is beyond loopback: keep the token", file=sys.stderr)
        return 2
    try:
        key = key_from_args(args)
    except ValueError as error:
        print(f"tidehold-gcs: {error}", file=sys.stderr)
        return 2
    token = None if args.no_token else os.environ.get(TOKEN_ENV) or new_token()
    http_port = WEB_HTTP.chosen(args.port, args.instance)
    mavlink_port = GCS.chosen(args.mavlink_port, args.instance)
    try:
        session = open_session(endpoints_from_args(args, "gcs", args.instance))
    except BusError as error:
        print(f"tidehold-gcs: {error}", file=sys.stderr)
        return 1
    try:
        link = VehicleLink(f"udpin:{args.mavlink_host}:{mavlink_port}", key)
    except (OSError, ValueError) as error:
        session.close()
        print(
            f"tidehold-gcs: cannot listen for MAVLink on udp {args.mavlink_host}:{mavlink_port}: {error}",
            file=sys.stderr,
        )
        return 1
    feed = BusFeed(session)
    guard = Guard(token, loopback)
    with guarded_server(guard):
        server = viser.ViserServer(host=args.host, port=http_port, verbose=False)
    app = WebGcs(server, feed, link)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    if not loopback:
        print(
            f"tidehold-gcs: WARNING: the web ground station (arm, disarm, targets) is served on "
            f"{args.host}:{server.get_port()}, beyond this machine: anyone with its URL can steer",
            file=sys.stderr,
        )
    query = "" if token is None else f"/?token={token}"
    print(
        f"tidehold-gcs web: http://{args.host}:{server.get_port()}{query} "
        f"(MAVLink on udp {args.mavlink_host}:{mavlink_port}{', signed' if key else ''})",
        file=sys.stderr,
        flush=True,
    )
    try:
        app.run_forever()
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
        server.stop()
        feed.close()
        link.close()
        session.close()
    return 0
