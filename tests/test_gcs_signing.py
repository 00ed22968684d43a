"""MAVLink 2 signing on the ground-station link: the keyed ground station is served, unsigned, wrongly signed
and replayed commands are dropped and counted, and SETUP_SIGNING turns it on and off."""

import socket

import pytest
from gcs_support import Client, MavProxy, Sitl, acks, mavlink
from pymavlink.dialects.v20 import common

from sim.wire.signing import key_from_passphrase

KEY = bytes(range(32))


def arm_command(sysid: int, arm: int) -> common.MAVLink_command_long_message:
    return common.MAVLink_command_long_message(
        sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, arm, 0, 0, 0, 0, 0, 0
    )


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    key_file = tmp_path_factory.mktemp("key") / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    with Sitl(autopilot_args=("--signing-key-file", str(key_file))) as s:
        yield s


def test_keyed_ground_station_is_served_and_unkeyed_commands_are_dropped(sitl):
    keyed = Client(sitl.gcs_port, key=KEY)
    unkeyed = Client(sitl.api_port)  # it can still read our signed frames
    try:
        assert keyed.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        unkeyed.mav.command_long_send(
            unkeyed.sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
        assert unkeyed.absent("COMMAND_ACK", duration_s=2.0)
        dropped = keyed.wait("SYS_STATUS", lambda m: m.errors_comm > 0, 5).errors_comm
        assert not keyed.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED

        wrong = common.MAVLink(None, 250, 190)
        wrong.signing.secret_key, wrong.signing.sign_outgoing = bytes(32 * [7]), True
        wrong.signing.timestamp = keyed.conn.mav.signing.timestamp
        autopilot = next(iter(keyed.conn.clients))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(arm_command(keyed.sysid, 1).pack(wrong), autopilot)
            assert acks(s) == []
        keyed.wait("SYS_STATUS", lambda m: m.errors_comm > dropped, 5)
    finally:
        keyed.close()
        unkeyed.close()


def test_a_replayed_signed_command_is_refused(sitl):
    keyed = Client(sitl.gcs_port, key=KEY)
    try:
        autopilot = next(iter(keyed.conn.clients))
        signed = arm_command(keyed.sysid, 0).pack(keyed.conn.mav)
        with (
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s,
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other,
        ):
            s.sendto(signed, autopilot)
            assert len(acks(s, 5.0, enough=1)) == 1
            s.sendto(signed, autopilot)  # the same bytes again
            other.sendto(signed, autopilot)  # and from elsewhere
            assert acks(s) == [] and acks(other) == []
    finally:
        keyed.close()


def test_setup_signing_turns_signing_on_and_off():
    with Sitl() as sitl:
        gcs = Client(sitl.gcs_port)
        try:
            key = key_from_passphrase("tidehold")  # as MAVProxy's `signing setup tidehold`
            gcs.mav.setup_signing_send(gcs.sysid, 1, list(key), 0)
            gcs.wait_text("Signing on")
            gcs.conn.setup_signing(key, sign_outgoing=False)  # checks incoming: our frames are now signed
            gcs.wait("HEARTBEAT", lambda m: m.get_signed())
            gcs.mav.command_long_send(
                gcs.sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0
            )
            assert gcs.absent("COMMAND_ACK", duration_s=2.0)  # still unsigned: dropped
            gcs.conn.mav.signing.sign_outgoing = True
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
            gcs.mav.setup_signing_send(gcs.sysid, 1, [0] * 32, 0)  # signed, all zero: off
            gcs.conn.disable_signing()  # (our "Signing off" comes unsigned: a keyed parser would drop it)
            assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        finally:
            gcs.close()


def test_mavproxy_signing_setup_then_only_its_signed_commands_count(tmp_path):
    with Sitl() as sitl:
        mavproxy = MavProxy(sitl.gcs_port, tmp_path)
        other = Client(sitl.api_port)  # no key: it reads our signed frames but cannot command
        try:
            mavproxy.expect(r"Detected vehicle", 30)
            other.wait("LOCAL_POSITION_NED", timeout_s=30)
            mavproxy.send("signing setup tidehold")
            mavproxy.expect(r"Sent secret_key")
            other.wait_text("Signing on")
            mavproxy.send("arm throttle")

            def armed(m):
                return m.get_srcComponent() == 1 and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED

            other.wait("HEARTBEAT", armed, 10)
            other.mav.command_long_send(
                other.sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0
            )
            assert other.absent("COMMAND_ACK", duration_s=2.0)
            assert armed(other.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1))
        finally:
            mavproxy.close()
            other.close()
