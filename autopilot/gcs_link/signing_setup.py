"""SETUP_SIGNING, as ArduPilot's GCS_Signing: a new MAVLink 2 signing key for every peer of the link (all
zero: signing off, refused when signing is required), kept in the state directory.

With a key already set, only a correctly signed message gets this far; without one, anyone on the link can set
one (as on ArduPilot): start with a key, or --signing-required, to close that. The signing itself (checking,
the timestamp, the saved state): `sim.wire.signing`.
"""

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["MESSAGE_HANDLERS"]


def on_setup_signing(link, peer, msg, now_s: float) -> None:
    if msg.target_system != link.sysid:
        return
    key = bytes(msg.secret_key)
    if not any(key) and link.config.signing_required:
        link.refuse("Signing off refused: signing required")
        return
    link.signing.key = key if any(key) else None
    link.signing.timestamp = max(link.signing.timestamp, msg.initial_timestamp)
    link.attach_signing()
    link.save_signing()
    link.statustext(mavlink.MAV_SEVERITY_NOTICE, "Signing on" if link.signing.on else "Signing off")


MESSAGE_HANDLERS = {"SETUP_SIGNING": on_setup_signing}
