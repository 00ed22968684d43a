"""What every process asks about the addresses it binds."""

import ipaddress

__all__ = ["is_loopback", "port_refusal", "sysid_refusal"]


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
