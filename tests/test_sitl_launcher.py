"""`tidehold-sitl` starts the whole SITL with one command and stops every child cleanly; two instances run
side by side without noticing each other."""

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gcs_support import mavutil
from pymavlink.dialects.v20 import common as mavlink
from sitl_support import free_tcp_port, free_udp_port, read_csv, spawn, stop, stop_all, wait_until

from sim.wire.datagram import parse_datagram

pytestmark = pytest.mark.slow

TIMEOUT_S = 120.0
TIDEHOLD_SITL = Path(sys.executable).with_name("tidehold-sitl")  # the console script, as a user runs it


def launch(*args: str, headless: bool = True) -> subprocess.Popen:
    """`tidehold-sitl` on free ports, with `args`."""
    ports = [
        "--sim-port",
        str(free_udp_port()),
        "--gcs-port",
        str(free_udp_port()),
        "--api-port",
        str(free_udp_port()),
        "--zenoh-port",
        str(free_tcp_port()),
    ]
    if headless:
        ports.append("--headless")
    else:
        ports += ["--web-port", str(free_tcp_port()), "--web-mavlink-port", str(free_udp_port())]
    return spawn([str(TIDEHOLD_SITL), *ports, *args])


def gcs_port(launcher: subprocess.Popen) -> int:
    return int(launcher.args[launcher.args.index("--gcs-port") + 1])


def children(pid: int) -> list[int]:
    """Pids of the processes whose parent is `pid` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # it ended while we looked
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def heartbeat_sysids(port: int, timeout_s: float) -> set[int]:
    """System ids of the autopilot heartbeats arriving on UDP `port` within timeout_s (at least one)."""
    sysids: set[int] = set()
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", port))
        sock.settimeout(timeout_s)
        while len(sysids) == 0:
            for m in parse_datagram(mav, sock.recvfrom(65535)[0]):
                if m.id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and m.get_srcComponent() == 1:
                    sysids.add(m.get_srcSystem())
    return sysids


def test_duration_runs_the_default_and_exits_0(tmp_path):
    launcher = launch("--duration", "30", "--log", str(tmp_path))
    try:
        assert launcher.wait(TIMEOUT_S) == 0, stop(launcher)
    finally:
        err = stop(launcher)
    assert "udp 127.0.0.1:" in err  # it said where to connect
    header, truth = read_csv(tmp_path / "plant.csv")
    assert truth.shape[0] == 30
    assert np.all(truth[:, header.index("armed")] == 1)  # armed in GUIDED from the first step
    _, steps = read_csv(tmp_path / "steps.csv")
    assert steps.shape[0] == 30
    assert np.linalg.norm(steps[-1, 2:5]) < np.linalg.norm(steps[0, 2:5])  # on its way to the paper's target
    tlog = mavutil.mavlink_connection(str(tmp_path / "gcs.tlog"))  # what MAVExplorer reads
    heartbeats = []
    while (m := tlog.recv_match(type="HEARTBEAT")) is not None:
        heartbeats.append(m)
    assert heartbeats and all(m.get_srcSystem() == 1 for m in heartbeats)
    assert heartbeats[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_ctrl_c_stops_every_child(tmp_path):
    launcher = launch(headless=False)
    try:
        assert heartbeat_sysids(gcs_port(launcher), TIMEOUT_S) == {1}  # the autopilot is up
        kids = wait_until(
            lambda: len(children(launcher.pid)) == 3 and children(launcher.pid),
            TIMEOUT_S,
            "the sim, the autopilot and the web GCS",
        )
        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(TIMEOUT_S) == 0
    finally:
        err = stop(launcher)
    assert [pid for pid in kids if alive(pid)] == [], err
    assert "stopped at t =" in err and "tidehold-autopilot: stopped" in err  # both stopped cleanly


def test_a_dying_child_stops_the_rest_and_fails():
    launcher = launch()
    try:
        heartbeat_sysids(gcs_port(launcher), TIMEOUT_S)
        kids = children(launcher.pid)
        autopilot = next(pid for pid in kids if "autopilot" in Path(f"/proc/{pid}/cmdline").read_text())
        os.kill(autopilot, signal.SIGKILL)
        assert launcher.wait(TIMEOUT_S) == 1
    finally:
        err = stop(launcher)
    assert "autopilot exited with code -9" in err
    assert [pid for pid in kids if alive(pid)] == []


def test_two_instances_side_by_side(tmp_path):
    args = ("--duration", "300", "--speedup", "60", "--controller", "lqr")
    first = launch("--instance", "0", "--log", str(tmp_path / "0"), *args)
    second = launch("--instance", "1", "--log", str(tmp_path / "1"), *args)
    try:
        assert heartbeat_sysids(gcs_port(first), TIMEOUT_S) == {1}
        assert heartbeat_sysids(gcs_port(second), TIMEOUT_S) == {2}
        assert first.wait(TIMEOUT_S) == 0
        assert second.wait(TIMEOUT_S) == 0
    finally:
        stop_all(first, second)
    _, a = read_csv(tmp_path / "0" / "plant.csv")
    _, b = read_csv(tmp_path / "1" / "plant.csv")
    assert a.shape[0] == 300
    np.testing.assert_array_equal(a, b)  # neither saw the other's frames: the same scenario, the same flight
