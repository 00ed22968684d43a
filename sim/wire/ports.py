"""The ports of a vehicle instance, one table every process reads; and what every process asks about them.

Instance N (`--instance N`, MAVLink system id N+1) adds INSTANCE_STRIDE·N to each default port, ArduPilot's
`--instance` rule with a wider stride: ArduPilot's 10 fits its own 14550/14551, but Tidehold also streams to
PX4's API port 14540, so one instance's MAVLink ports span 14540..14551, more than 10. With 20, instance N
owns 14540 + 20·N .. 14559 + 20·N whole and no two instances share a port (docs/internals.md, Ports).
"""

import ipaddress
from dataclasses import dataclass

__all__ = [
    "API",
    "GCS",
    "HIL",
    "INSTANCE_HELP",
    "INSTANCE_STRIDE",
    "PORTS",
    "WEB_HTTP",
    "WEB_MAVLINK",
    "ZENOH",
    "Port",
    "instance_sysid",
    "is_loopback",
    "port_refusal",
    "sysid_refusal",
]

INSTANCE_STRIDE = 20
INSTANCE_HELP = f"vehicle instance N: every default port + {INSTANCE_STRIDE}·N, MAVLink system id N+1"


def instance_sysid(instance: int) -> int:
    """The MAVLink system id of vehicle instance `instance` when no --sysid says otherwise."""
    return instance + 1


@dataclass(frozen=True)
class Port:
    """A default port: instance 0's number and its protocol."""

    base: int
    protocol: str  # "udp" or "tcp": a UDP and a TCP port of the same number do not collide

    def of(self, instance: int) -> int:
        """This port of vehicle instance `instance`."""
        return self.base + INSTANCE_STRIDE * instance

    def chosen(self, flag_value: int | None, instance: int) -> int:
        """A port flag's value, or (None, not given) this port of `instance`."""
        return self.of(instance) if flag_value is None else flag_value

    @property
    def default_text(self) -> str:
        """The default as a help text says it."""
        return f"{self.base} + {INSTANCE_STRIDE}·N"


HIL = Port(4560, "udp")  # the sim listens for the autopilot (PX4's simulator port)
GCS = Port(14550, "udp")  # the autopilot streams to QGroundControl, MAVProxy (MAVLink's GCS port)
API = Port(14540, "udp")  # the autopilot streams to MAVSDK, scripts, tidehold-gcs (PX4's offboard port)
WEB_MAVLINK = Port(14551, "udp")  # tidehold-sitl's web GCS hears the autopilot (ArduPilot's second output)
WEB_HTTP = Port(8080, "tcp")  # the web GCS serves its page
ZENOH = Port(7447, "tcp")  # the autopilot's Zenoh router listens (Zenoh's default)
PORTS = {"hil": HIL, "gcs": GCS, "api": API, "web-mavlink": WEB_MAVLINK, "web-http": WEB_HTTP, "zenoh": ZENOH}


def is_loopback(host: str) -> bool:
    """Whether `host` (an address to bind or to send to) is this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def port_refusal(flag: str, port: int, instance: int = 0, zero_ok: bool = False) -> str | None:
    """Why `port` (given by `flag`, or its default moved by --instance) cannot be used, or None."""
    low = 0 if zero_ok else 1
    if low <= port <= 65535:
        return None
    moved = f" (moved by --instance {instance})" if instance else ""
    return f"{flag} {port}{moved}: ports are {low}..65535"


def sysid_refusal(sysid: int, instance: int = 0) -> str | None:
    """Why `sysid` (from --sysid, or --instance + 1) is not a MAVLink system id, or None."""
    if 1 <= sysid <= 255:
        return None
    return f"--sysid {sysid}{f' (from --instance {instance})' if instance else ''}: system ids are 1..255"
