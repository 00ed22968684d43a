"""Command-line tools for the Zenoh state bus: `tidehold-gcs echo`, `record` and `replay` (docs/bus.md).

A recording is a file of length-prefixed msgpack records: first the header ``["tidehold-bus", 1]``, then one
``[t_s, key, payload]`` per sample, t_s the wall time since the recording started [s] and payload the sample's
bytes exactly as they travelled, so a replay puts on the bus what was recorded, whatever its schema.
"""

import argparse
import json
import signal
import struct
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from queue import Empty, SimpleQueue

import msgspec
import zenoh

from sim.wire.bus import BusError, add_zenoh_arguments, decoder_for, endpoints_from_args, open_session
from sim.wire.schemas import ControlSample, StatusSample, TruthSample

__all__ = ["SCHEMAS", "decode_sample", "echo", "read_recording", "record", "replay"]

SCHEMAS = (ControlSample, StatusSample, TruthSample)
RECORDING_HEADER = ["tidehold-bus", 1]
_LENGTH = struct.Struct("<I")
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

decode_sample = decoder_for(*SCHEMAS).decode
"""Decode any Tidehold bus payload to its schema struct; msgspec.DecodeError / ValidationError otherwise."""


def sample_json(key_expr: str, payload: bytes) -> str:
    """One line for `echo`: the key and the decoded sample as a JSON object (or why it does not decode)."""
    try:
        sample = decode_sample(payload)
    except msgspec.MsgspecError as error:
        return json.dumps(
            {"key": key_expr, "error": f"not a Tidehold sample: {error}", "bytes": len(payload)}
        )
    fields = msgspec.structs.asdict(sample)
    return json.dumps({"key": key_expr, "schema": sample.__struct_config__.tag, **fields}, allow_nan=True)


def _subscribe(session: zenoh.Session, keys: list[str]) -> tuple[SimpleQueue, list]:
    """Subscribers to `keys` feeding one queue of (key, payload); the Zenoh threads only enqueue."""
    queue: SimpleQueue = SimpleQueue()

    def on_sample(sample: zenoh.Sample) -> None:
        queue.put((str(sample.key_expr), sample.payload.to_bytes()))

    return queue, [session.declare_subscriber(k, on_sample) for k in keys]


def _session(args, role: str) -> zenoh.Session:
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # stop as on Ctrl-C: files closed, session too
    try:
        return open_session(endpoints_from_args(args, role, args.instance))
    except BusError as error:
        raise SystemExit(f"tidehold-gcs: {error}") from error


def _valid_keys(keys: list[str]) -> list[str]:
    for k in keys:
        try:
            zenoh.KeyExpr(k)
        except zenoh.ZError as error:
            raise SystemExit(f"tidehold-gcs: bad key expression {k!r}: {error}") from error
    return keys


def _drain(queue: SimpleQueue, deadline_s: float | None) -> Iterator[tuple[str, bytes]]:
    """(key, payload) pairs from the queue until deadline_s (monotonic; None: forever)."""
    while deadline_s is None or time.monotonic() < deadline_s:
        timeout = 0.2 if deadline_s is None else max(min(0.2, deadline_s - time.monotonic()), 0.0)
        try:
            yield queue.get(timeout=timeout)
        except Empty:
            continue


def echo(args: argparse.Namespace) -> int:
    """Print each sample on the keys as one JSON line; stop after --count samples or --duration seconds."""
    session = _session(args, "gcs")
    try:
        queue, _subs = _subscribe(session, _valid_keys(args.key))
        deadline = None if args.duration is None else time.monotonic() + args.duration
        for n, (key_expr, payload) in enumerate(_drain(queue, deadline), 1):
            print(sample_json(key_expr, payload), flush=True)
            if args.count is not None and n >= args.count:
                break
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    return EXIT_OK


def record(args: argparse.Namespace) -> int:
    """Write every sample on the keys to --out until Ctrl-C or --duration; prints the count per key."""
    session = _session(args, "gcs")
    counts: dict[str, int] = {}
    try:
        out = args.out.open("wb")
    except OSError as error:
        session.close()
        raise SystemExit(f"tidehold-gcs: cannot write {args.out}: {error}") from error
    encoder = msgspec.msgpack.Encoder()

    def write(record) -> None:
        data = encoder.encode(record)
        out.write(_LENGTH.pack(len(data)) + data)

    try:
        write(RECORDING_HEADER)
        queue, _subs = _subscribe(session, _valid_keys(args.key))
        start = time.monotonic()
        deadline = None if args.duration is None else start + args.duration
        try:
            for key_expr, payload in _drain(queue, deadline):
                write([time.monotonic() - start, key_expr, payload])
                counts[key_expr] = counts.get(key_expr, 0) + 1
        except KeyboardInterrupt:
            pass
    finally:
        out.close()
        session.close()
    for key_expr, n in sorted(counts.items()):
        print(f"{key_expr}: {n} samples", file=sys.stderr)
    return EXIT_OK


def read_recording(path: Path) -> Iterator[tuple[float, str, bytes]]:
    """The (t_s, key, payload) records of a recording; ValueError when it is not one (or is cut short)."""
    decoder = msgspec.msgpack.Decoder()
    with path.open("rb") as f:
        first = True
        while header := f.read(_LENGTH.size):
            data = f.read(_LENGTH.unpack(header)[0]) if len(header) == _LENGTH.size else b""
            if not data or len(data) != _LENGTH.unpack(header)[0]:
                raise ValueError(f"{path}: truncated record")
            try:
                item = decoder.decode(data)
            except msgspec.DecodeError as error:
                raise ValueError(f"{path}: not a Tidehold bus recording ({error})") from error
            if first:
                if item != RECORDING_HEADER:
                    raise ValueError(f"{path}: not a Tidehold bus recording (header {item!r})")
                first = False
                continue
            t_s, key_expr, payload = item
            yield float(t_s), str(key_expr), bytes(payload)
        if first:
            raise ValueError(f"{path}: empty file, not a Tidehold bus recording")


def replay(args: argparse.Namespace, stop: threading.Event | None = None) -> int:
    """Put a recording back on the bus with its timing (× --speed). It stands in for the autopilot: by default
    its session is the router on the autopilot's endpoint, so ground stations connect to it as usual."""
    if not args.speed > 0:
        raise SystemExit("tidehold-gcs: --speed must be > 0")
    try:
        records = list(read_recording(args.file))
    except (OSError, ValueError) as error:
        print(f"tidehold-gcs: {error}", file=sys.stderr)
        return EXIT_FAILED
    session = _session(args, "autopilot")
    stop = stop or threading.Event()
    try:
        publishers = {k: session.declare_publisher(k) for k in {k for _, k, _ in records}}
        if args.wait_s > 0:
            stop.wait(args.wait_s)  # subscribers need a moment to connect; puts before that are lost
        start = time.monotonic()
        for t_s, key_expr, payload in records:
            if stop.wait(max(start + t_s / args.speed - time.monotonic(), 0.0)):
                break
            publishers[key_expr].put(payload)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    print(f"tidehold-gcs: replayed {len(records)} samples from {args.file}", file=sys.stderr)
    return EXIT_OK


def add_echo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("key", nargs="+", help="key expression, e.g. tidehold/1/autopilot/control or tidehold/**")
    p.add_argument("--count", type=int, default=None, help="stop after this many samples")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    add_zenoh_arguments(p)


def add_record_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("key", nargs="+", help="key expressions to record, e.g. 'tidehold/*/autopilot/*'")
    p.add_argument("--out", type=Path, required=True, help="recording file to write")
    p.add_argument(
        "--duration", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)"
    )
    add_zenoh_arguments(p)


def add_replay_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=Path, help="a recording made by `tidehold-gcs record`")
    p.add_argument("--speed", type=float, default=1.0, help="multiple of the recorded pace (default 1)")
    p.add_argument(
        "--wait-s", type=float, default=2.0, help="wait this long for subscribers first (default 2 s)"
    )
    add_zenoh_arguments(p)
