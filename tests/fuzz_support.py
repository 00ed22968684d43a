"""Hostile datagrams for the fuzz test (tests/test_fuzz.py) and its long run (benchmarks/bench_fuzz.py),
and the vehicle state they must not change.

`hostile_datagrams` yields, seeded, what a stranger on the link might send: random bytes, MAVLink 1 and 2
frames with flipped bytes, frames for another system, unknown message ids, junk and out-of-range parameters,
mission counts of 65535 and items out of order, commands with non-finite or unknown values, setpoints beyond
the limits. None of it is a valid request for a change, so `snapshot` must read the same after any burst.
"""

import contextlib
import math
import os
import random
import struct
import time
from collections.abc import Iterator

from gcs_support import Client
from pymavlink.dialects.v20 import common as mavlink

from sim.wire.position_target import MASK_POSITION_YAW

__all__ = ["autopilot_hil_port", "blast", "hostile_datagrams", "snapshot"]

# Values no parameter, command or setpoint may take (a fence of 1e30 m or a depth of 3.4e38 m is no target).
HOSTILE = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e30, -1e30)
KNOWN_PARAMS = (b"LQR_R", b"CTRL_TYPE", b"FENCE_RADIUS", b"FENCE_ALT_MIN", b"FS_GCS_ENABLE", b"WPNAV_SPEED")
WATCHED_PARAMS = ("LQR_R", "CTRL_TYPE", "FENCE_RADIUS", "FENCE_ALT_MIN", "FS_GCS_ENABLE", "WPNAV_SPEED")


def _hostile_messages(rng: random.Random, sysid: int) -> list:
    other = sysid % 255 + 1  # another system: never 0 (broadcast) nor ours

    def e() -> float:
        return rng.choice(HOSTILE)

    command = mavlink.MAVLink_command_long_message
    return [
        command(other, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0),
        command(sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, math.nan, e(), 0, 0, 0, 0, 0),
        command(sysid, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, rng.choice([9999, -1, math.nan]), 0, 0, 0, 0, 0),
        command(sysid, 1, rng.randrange(1, 65535), 0, e(), e(), e(), e(), e(), e(), e()),
        mavlink.MAVLink_command_int_message(
            other, 1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 1, 4, 0, 0, 0, 0, 0
        ),
        mavlink.MAVLink_set_mode_message(other, 1, 4),
        mavlink.MAVLink_param_set_message(sysid, 1, rng.choice(KNOWN_PARAMS), e(), 9),  # 9: REAL32
        mavlink.MAVLink_param_set_message(other, 1, b"LQR_R", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
        mavlink.MAVLink_param_set_message(
            sysid, 1, bytes(rng.randrange(33, 127) for _ in range(rng.randrange(1, 17))), 1.0, 9
        ),
        mavlink.MAVLink_mission_count_message(sysid, 1, 65535, 0),
        mavlink.MAVLink_mission_count_message(other, 1, 2, 0),
        mavlink.MAVLink_mission_item_int_message(
            sysid, 1, rng.randrange(1, 65535), 0, 16, 0, 1, e(), e(), e(), e(), 0, 0, e(), 0
        ),
        mavlink.MAVLink_mission_clear_all_message(other, 1, 0),
        mavlink.MAVLink_mission_set_current_message(sysid, 1, rng.randrange(1, 65535)),
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, MASK_POSITION_YAW, e(), e(), e(), *[0] * 6, e(), 0
        ),
        mavlink.MAVLink_manual_control_message(other, 1000, 1000, 1000, 1000, 0),
        mavlink.MAVLink_setup_signing_message(other, 1, [rng.randrange(256) for _ in range(32)], 0),
    ]


def _packed(message, mav: mavlink.MAVLink) -> bytes:
    """The wire bytes, or b"" for a value pymavlink will not pack (that one is skipped)."""
    try:
        return message.pack(mav)
    except (struct.error, OverflowError):
        return b""


def hostile_datagrams(rng: random.Random, sysid: int) -> Iterator[bytes]:
    """An endless seeded stream of hostile datagrams for the vehicle `sysid`."""
    mav2 = mavlink.MAVLink(None, 250, 190)
    mav1 = mavlink.MAVLink(None, 250, 190)
    mav1.WIRE_PROTOCOL_VERSION = "1.0"
    while True:
        kind = rng.randrange(5)
        if kind == 0:
            yield rng.randbytes(rng.randrange(0, 300))
            continue
        message = rng.choice(_hostile_messages(rng, sysid))
        data = bytearray(_packed(message, rng.choice([mav1, mav2]) if kind == 1 else mav2))
        if not data:
            continue
        if kind == 1:  # corrupted: bytes flipped, or cut short
            for _ in range(rng.randrange(1, 4)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            if rng.random() < 0.3:
                data = data[: rng.randrange(len(data))]
        elif kind == 2 and len(data) > 9:  # an id the dialect lacks
            data[7:10] = rng.randrange(20000, 2**24).to_bytes(3, "little")
        yield bytes(data)


def snapshot(c: Client, timeout_s: float = 10.0) -> dict:
    """What hostile traffic must not change: arming, mode, target, watched parameters, mission count; read
    over MAVLink (so it also shows the vehicle still answers)."""
    c.drain()
    heartbeat = c.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout_s)
    target = c.wait("POSITION_TARGET_LOCAL_NED", timeout_s=timeout_s)
    params = {}
    for name in WATCHED_PARAMS:
        c.mav.param_request_read_send(c.sysid, 1, name.encode(), -1)
        params[name] = c.wait("PARAM_VALUE", lambda m, n=name: m.param_id == n, timeout_s).param_value
    c.mav.mission_request_list_send(c.sysid, 1, 0)
    count = c.wait("MISSION_COUNT", timeout_s=timeout_s).count
    return {
        "armed": bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
        "mode": heartbeat.custom_mode,
        "target": (round(target.x, 3), round(target.y, 3), round(target.z, 3)),
        "params": params,
        "mission": count,
    }


def blast(sock, address, datagrams: Iterator[bytes], n: int, pause_every: int = 200) -> None:
    """Send n datagrams to address; a short pause every `pause_every` lets the receiver's buffer drain (a
    full buffer drops datagrams in the kernel, which tests nothing)."""
    for i in range(n):
        with contextlib.suppress(OSError):  # e.g. an ICMP port unreachable reported on a later send
            sock.sendto(next(datagrams), address)
        if i % pause_every == pause_every - 1:
            time.sleep(0.005)


def autopilot_hil_port(sitl) -> int:
    """The HIL port of a `gcs_support.Sitl`'s autopilot, from its start-up line."""
    for line in os.pread(sitl.autopilot.log.fileno(), 1 << 16, 0).decode().splitlines():
        if "HIL udp port" in line:
            return int(line.split("HIL udp port ")[1].split()[0])
    raise AssertionError("the autopilot did not say its HIL port")
