"""The MAVLink ground-station link against an attacker on the same machine or network: a real autopilot
process (no sim needed: a disarm is always accepted, so its COMMAND_ACK tells whether a command got through).

* not answered on this machine's LAN address unless bound there on purpose (and then it warns);
* one packet signed with a wrong key and a maximal timestamp does not lock the ground station out;
* a signed command captured before a restart is refused after it (`--state-dir` keeps the replay state);
* `--signing-required` will not start without a key and refuses SETUP_SIGNING turning signing off.
"""

import socket

import pytest
from gcs_support import Client, Sitl, acks, mavlink
from pymavlink.dialects.v20 import common
from sitl_support import start, stop

KEY = bytes(range(32))
DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def disarm(sysid: int) -> common.MAVLink_command_long_message:
    return common.MAVLink_command_long_message(sysid, 1, DISARM, 0, 0, 0, 0, 0, 0, 0, 0)


def lan_address() -> str | None:
    """A non-loopback IPv4 address of this machine (connecting a UDP socket sends nothing), or None."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: only the route is looked up
        except OSError:
            return None
        address = s.getsockname()[0]
    return None if address.startswith("127.") or address == "0.0.0.0" else address


def link_port(client: Client) -> int:
    """The autopilot's GCS-link port, from where its stream comes."""
    return next(iter(client.conn.clients))[1]


def answers_at(address: str, port: int) -> bool:
    """Whether a COMMAND_LONG sent from `address` to `address`:port (this machine only) gets a COMMAND_ACK."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((address, 0))
        s.sendto(disarm(0).pack(common.MAVLink(None, 250, 190)), (address, port))
        return bool(acks(s, 2.0, enough=1))


@pytest.mark.parametrize("listen", [None, "0.0.0.0"])
def test_the_lan_address_is_answered_only_when_bound_there_on_purpose(listen):
    address = lan_address()
    if address is None:
        pytest.skip("this machine has no non-loopback IPv4 address")
    sitl = Sitl(autopilot_args=() if listen is None else ("--gcs-listen-host", listen))
    sitl.start_autopilot()
    client = Client(sitl.gcs_port)
    try:
        port = link_port(client)
        assert answers_at("127.0.0.1", port)  # the link works
        assert answers_at(address, port) == (listen is not None)
    finally:
        client.close()
        err = sitl.stop_autopilot()
    assert ("WARNING: the MAVLink GCS link" in err) == (listen is not None)
    if listen is not None:
        assert "anyone who can reach it can arm" in err and "signing is off" in err


def test_a_wrong_key_with_a_maximal_timestamp_does_not_lock_the_ground_station_out(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text(KEY.hex())
    sitl = Sitl(autopilot_args=("--signing-key-file", str(key_file)))
    sitl.start_autopilot()
    keyed = Client(sitl.gcs_port, key=KEY)
    try:
        port = link_port(keyed)
        ours = keyed.conn.mav.signing
        attacker = common.MAVLink(None, keyed.conn.mav.srcSystem, keyed.conn.mav.srcComponent)
        attacker.signing.secret_key, attacker.signing.sign_outgoing = bytes(32 * [7]), True
        attacker.signing.link_id, attacker.signing.timestamp = ours.link_id, 2**48 - 10
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(3):  # from another address, on the ground station's own stream
                s.sendto(disarm(keyed.sysid).pack(attacker), ("127.0.0.1", port))
            assert acks(s) == []
        keyed.wait("SYS_STATUS", lambda m: m.errors_comm >= 3, 5)
        assert keyed.command(DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        assert keyed.command(DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        keyed.close()
        sitl.stop_autopilot()


def test_a_signed_command_captured_before_a_restart_is_refused_after_it(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_text(KEY.hex())
    sitl = Sitl(autopilot_args=("--signing-key-file", str(key_file), "--state-dir", str(tmp_path / "state")))
    sitl.start_autopilot()
    keyed = Client(sitl.gcs_port, key=KEY)
    try:
        captured = disarm(keyed.sysid).pack(keyed.conn.mav)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(captured, ("127.0.0.1", link_port(keyed)))
            assert len(acks(s, 5.0, enough=1)) == 1  # the vehicle took it (and the attacker saw it pass)
    finally:
        keyed.close()
    sitl.stop_autopilot()
    assert (tmp_path / "state" / "signing.json").stat().st_mode & 0o077 == 0  # the key is private

    sitl.start_autopilot()
    keyed = Client(sitl.gcs_port, key=KEY)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(captured, ("127.0.0.1", link_port(keyed)))
            assert acks(s) == []
        keyed.wait("SYS_STATUS", lambda m: m.errors_comm >= 1, 5)
        assert keyed.command(DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED  # the real GCS still commands
    finally:
        keyed.close()
        sitl.stop_autopilot()


def test_signing_required_needs_a_key_and_cannot_be_turned_off(tmp_path):
    process = start("autopilot", "--signing-required", "--gcs-port", "0", "--api-port", "0")
    assert process.wait(30) == 2
    err = stop(process)
    assert "--signing-required: no signing key" in err and "Traceback" not in err

    key_file = tmp_path / "key"
    key_file.write_text(KEY.hex())
    sitl = Sitl(autopilot_args=("--signing-key-file", str(key_file), "--signing-required"))
    sitl.start_autopilot()
    keyed = Client(sitl.gcs_port, key=KEY)
    try:
        keyed.mav.setup_signing_send(keyed.sysid, 1, [0] * 32, 0)  # signed, all zero: "signing off"
        keyed.wait_text("Signing off refused: signing required")
        assert keyed.command(DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED  # still signed, still served
    finally:
        keyed.close()
        sitl.stop_autopilot()


