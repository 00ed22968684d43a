"""The Zenoh state bus: schema, session configuration, and real processes on free ports.

A subscriber in another process (`tidehold-gcs echo`) receives every control step of a lockstep SITL with no
gap in the sequence numbers; `record` and `replay` carry samples byte for byte; bad configurations and
payloads are refused with a message.
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import msgspec
import numpy as np
import pytest
from sitl_support import ROOT, free_tcp_port, free_udp_port, start, stop

from gcs.bus_tools import RECORDING_HEADER, decode_sample, read_recording
from sim.wire.bus import BusError, ZenohEndpoints, encode, key, open_session, sysid_of, zenoh_config
from sim.wire.schemas import ControlSample, TruthSample

TIMEOUT_S = 60.0




def control(seq: int) -> ControlSample:
    z12, z6 = [0.0] * 12, [0.0] * 6
    return ControlSample(
        seq=seq, time_usec=20000 * seq, mode="GUIDED", armed=True, controller="coc-paper", x12=z12,
        target_ned_m=[1.0, 2.0, 3.0], target_yaw_rad=0.5, error=z12, x_delta=z12, x_eps=z12, tau_delta=z6,
        tau_eps=z6, tau=z6, thrust_n=[float(seq)] * 8, j_k=1.5, det=1e-80, active=False, controller_ran=True,
        loop_us=250.0, period_us=20000.0,
    )


# ---- schema and configuration (pure) -----------------------------------------------------------------------


def test_samples_round_trip_and_other_versions_are_refused():
    sample = control(7)
    payload = encode(sample)
    assert decode_sample(payload) == sample
    assert len(payload) <= 9 * 98 + 64  # compact: 98 float64s of 9 bytes, a few small fields, no field names
    # The same layout under another version's tag is refused, not misread.
    fields = msgspec.msgpack.decode(payload)
    assert fields[0] == "control/1"
    fields[0] = "control/2"
    with pytest.raises(msgspec.ValidationError, match="control/2"):
        decode_sample(msgspec.msgpack.encode(fields))
    with pytest.raises(msgspec.DecodeError):
        decode_sample(b"\xc1 not msgpack")
    truth = TruthSample(seq=1, time_usec=20000, pos_ned_m=[0.0, 0.0, 10.0], quat=[1.0, 0.0, 0.0, 0.0],
                        nu_body=[0.0] * 6, current_ned_m_s=[0.2, 0.1, 0.0], disturbance_body=[0.0] * 6,
                        thrust_n=[0.0] * 8, armed=False)
    assert decode_sample(encode(truth)) == truth


def test_keys_name_the_vehicle():
    assert key(3, "autopilot/control") == "tidehold/3/autopilot/control"
    assert sysid_of("tidehold/3/autopilot/control") == 3
    assert sysid_of("other/3/x") is None
    assert sysid_of("tidehold/x/autopilot/control") is None


def test_bad_configurations_are_refused_with_a_reason(tmp_path: Path):
    with pytest.raises(BusError, match="mode must be one of"):
        zenoh_config(ZenohEndpoints(mode="hub"))
    with pytest.raises(BusError, match="bad Zenoh configuration"):
        zenoh_config(ZenohEndpoints(config_file=tmp_path / "missing.json5"))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(BusError, match="bad Zenoh configuration"):
        zenoh_config(ZenohEndpoints(config_file=bad))
    with pytest.raises(BusError, match="bad Zenoh endpoint 'tcp/not-an-address'"):
        open_session(ZenohEndpoints("peer", (), ("tcp/not-an-address",)))
    with pytest.raises(BusError, match="cannot open the Zenoh session"):
        open_session(ZenohEndpoints("peer", ("tcp/192.0.2.1:7447",), ()))  # not an address of this host
    port = free_tcp_port()
    first = open_session(ZenohEndpoints("router", (f"tcp/127.0.0.1:{port}",), ()))
    try:
        with pytest.raises(BusError, match="in use"):
            open_session(ZenohEndpoints("router", (f"tcp/127.0.0.1:{port}",), ()))
    finally:
        first.close()


def test_a_config_file_sets_the_mode_and_the_flags_override_its_endpoints(tmp_path: Path):
    path = tmp_path / "zenoh.json5"
    path.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:1"] } }')
    config = zenoh_config(ZenohEndpoints(connect=("tcp/127.0.0.1:7000",), config_file=path))
    assert json.loads(config.get_json("mode")) == "client"
    assert json.loads(config.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7000"]
    assert json.loads(zenoh_config(ZenohEndpoints("peer")).get_json("scouting/multicast/enabled")) is False


# ---- processes ---------------------------------------------------------------------------------------------


def gcs(*args: str) -> subprocess.Popen:
    """`tidehold-gcs args` with its stdout piped to this test (stderr as `sitl_support.start` keeps it)."""
    log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (lives as long as the child; `stop` closes it)
    process = subprocess.Popen([sys.executable, "-m", "gcs", *args], cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=log, text=True)
    process.log = log
    return process


def json_lines(process: subprocess.Popen, count: int) -> list[dict]:
    """`count` JSON lines from the process's stdout (its exit before that fails the test)."""
    lines = []
    while len(lines) < count:
        line = process.stdout.readline()
        if not line:
            raise AssertionError(f"{process.args[3]} ended after {len(lines)} lines: {stop(process)}")
        lines.append(json.loads(line))
    return lines


def test_record_and_replay_carry_samples_byte_for_byte(tmp_path: Path):
    recording = tmp_path / "in.bus"
    samples = [encode(control(seq)) for seq in range(40)]
    with recording.open("wb") as f:
        for record in (RECORDING_HEADER, *([0.01 * i, "tidehold/5/autopilot/control", s] for i, s in
                                           enumerate(samples))):
            data = msgspec.msgpack.encode(record)
            f.write(len(data).to_bytes(4, "little") + data)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "out.bus"
    recorder = gcs("record", "tidehold/**", "--out", str(out), "--duration", "30",
                   "--zenoh-connect", endpoint)
    echo = gcs("echo", "tidehold/5/autopilot/control", "--count", "40", "--zenoh-connect", endpoint)
    replay = gcs("replay", str(recording), "--wait-s", "4", "--zenoh-listen", endpoint)
    try:
        lines = json_lines(echo, 40)
        assert [line["seq"] for line in lines] == list(range(40))
        assert lines[3]["schema"] == "control/1" and lines[3]["thrust_n"] == [3.0] * 8
        assert lines[3]["key"] == "tidehold/5/autopilot/control"
        assert replay.wait(TIMEOUT_S) == 0
    finally:
        for p in (echo, replay):
            stop(p)
        stop(recorder)  # SIGTERM: it closes the file it writes
    recorded = list(read_recording(out))
    assert [payload for _, _, payload in recorded] == samples
    times = np.array([t for t, _, _ in recorded])
    assert np.all(np.diff(times) >= 0)


def test_bad_recordings_and_endpoints_are_refused_with_a_message(tmp_path: Path):
    bad = tmp_path / "bad.bus"
    bad.write_bytes(b"\x05\x00\x00\x00abc")
    replay = gcs("replay", str(bad), "--zenoh-listen", f"tcp/127.0.0.1:{free_tcp_port()}")
    assert replay.wait(TIMEOUT_S) == 1
    assert "truncated record" in stop(replay)
    empty = tmp_path / "empty.bus"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty file"):
        list(read_recording(empty))
    echo = gcs("echo", "tidehold/**", "--zenoh-connect", "tcp/not-an-address")
    assert echo.wait(TIMEOUT_S) == 1
    assert "tidehold-gcs: bad Zenoh endpoint 'tcp/not-an-address'" in stop(echo)


def test_a_subscriber_process_gets_every_control_step_in_lockstep(tmp_path: Path):
    """sim + autopilot at 50 Hz in lockstep; `tidehold-gcs echo` in a third process sees consecutive sequence
    numbers one control period of sim time apart, and the sim's truth at the same steps."""
    sim_port, endpoint = free_udp_port(), f"tcp/127.0.0.1:{free_tcp_port()}"
    echo = gcs("echo", "tidehold/1/autopilot/control", "tidehold/1/sim/truth", "--count", "600",
               "--zenoh-connect", endpoint)
    autopilot = start("autopilot", "--vehicle", "bluerov2-heavy", "--sim-port", str(sim_port), "--gcs-port",
                      str(free_udp_port()), "--api-port", str(free_udp_port()), "--arm-on-start",
                      "--zenoh-listen", endpoint)
    sim = start("sim", "--vehicle", "bluerov2-heavy", "--port", str(sim_port), "--speedup", "2",
                "--zenoh-connect", endpoint)
    try:
        lines = json_lines(echo, 600)
    finally:
        for p in (echo, sim, autopilot):
            stop(p)
    control_lines = [line for line in lines if line["schema"] == "control/1"]
    truth_lines = [line for line in lines if line["schema"] == "truth/1"]
    assert len(control_lines) > 250 and len(truth_lines) > 250
    seq = np.array([line["seq"] for line in control_lines])
    t = np.array([line["time_usec"] for line in control_lines])
    assert np.all(np.diff(seq) == 1), "gaps in the control sequence"
    assert np.all(np.diff(t) == 20000), "not one 50 Hz control period apart"
    assert all(line["armed"] and line["controller_ran"] for line in control_lines)
    assert all(np.isfinite(line["loop_us"]) and line["loop_us"] > 0 for line in control_lines)
    truth_seq = np.array([line["seq"] for line in truth_lines])
    truth_t = np.array([line["time_usec"] for line in truth_lines])
    assert np.all(np.diff(truth_seq) == 1) and np.all(np.diff(truth_t) == 20000)
    # The truth after step k is the state the autopilot steps on at k + 1: the same position.
    by_time = {line["time_usec"]: line for line in control_lines}
    common = [line for line in truth_lines if line["time_usec"] in by_time]
    assert len(common) > 200
    for line in common[:50]:
        np.testing.assert_allclose(by_time[line["time_usec"]]["x12"][:3], line["pos_ned_m"], atol=1e-4)
