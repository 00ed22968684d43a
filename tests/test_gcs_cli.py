"""`tidehold-gcs` against a running `tidehold-sitl` (bluerov2-heavy, speed-up max): exit codes, messages, and
the vehicle really at the setpoint after `hover`."""

import math
import subprocess
import sys

import pytest
from gcs_support import ROOT, Client, Launched, Sitl, free_udp_port, ground_station


@pytest.fixture(scope="module")
def sitl():
    with Launched() as s:
        yield s


@pytest.fixture(scope="module")
def watcher(sitl):
    c = Client(sitl.gcs_port)
    yield c
    c.close()


def gcs(sitl, *args, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    url = f"udpin:127.0.0.1:{sitl.api_port}"
    return subprocess.run(
        [sys.executable, "-m", "gcs", "--connect", url, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_hover_reaches_the_setpoint_and_exits_0(sitl, watcher):
    assert gcs(sitl, "mode", "POSHOLD").returncode == 0  # the launcher started it armed in GUIDED
    assert gcs(sitl, "disarm").returncode == 0
    watcher.drain()
    p = watcher.wait("LOCAL_POSITION_NED")
    target = (round(p.x + 1.5, 2), round(p.y - 1.0, 2), round(p.z + 0.5, 2))
    r = gcs(sitl, "hover", *map(str, target), "--yaw", "20", "--radius", "0.4")
    assert r.returncode == 0, r.stderr
    assert "reached" in r.stdout
    watcher.drain()
    here = watcher.wait("LOCAL_POSITION_NED")
    assert math.dist((here.x, here.y, here.z), target) < 0.6
    hb = watcher.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1)
    assert hb.custom_mode == 4 and hb.base_mode & 128  # it switched to GUIDED and armed


def test_status_arm_disarm_mode(sitl):
    r = gcs(sitl, "disarm")
    assert (r.returncode, r.stdout.strip()) == (0, "disarmed")
    r = gcs(sitl, "mode", "poshold")
    assert (r.returncode, r.stdout.strip()) == (0, "mode POSHOLD")
    r = gcs(sitl, "status")
    assert r.returncode == 0
    assert "POSHOLD" in r.stdout and "disarmed" in r.stdout and "position NED" in r.stdout


def test_refusals_have_messages_and_exit_codes(sitl, tmp_path):
    r = gcs(sitl, "mode", "AUTO")  # no mission loaded
    assert r.returncode == 1 and "no mission" in r.stderr
    r = gcs(sitl, "mode", "WARP")
    assert r.returncode == 2 and "unknown mode" in r.stderr and "GUIDED" in r.stderr
    r = gcs(sitl, "param", "set", "SMC_RHO", "1e9")
    assert r.returncode == 1 and "out of range" in r.stderr
    r = gcs(sitl, "param", "get", "NOT_A_PARAM")
    assert r.returncode == 1 and "unknown" in r.stderr
    bad = tmp_path / "bad.txt"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tnorth\t8\t0\t1\n")
    r = gcs(sitl, "mission", "upload", str(bad))
    assert r.returncode == 1 and "line 2" in r.stderr
    r = gcs(sitl, "hover", "0", "0", "nan")
    assert r.returncode == 2
    r = gcs(sitl, "hover", "500", "500", "50", "--timeout", "2")
    assert r.returncode == 3 and "not within" in r.stderr
    assert "Traceback" not in r.stderr


def test_no_vehicle_exits_3():
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs",
            "--connect",
            f"udpin:127.0.0.1:{free_udp_port()}",
            "--wait",
            "1",
            "status",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 3 and "no autopilot" in r.stderr


def test_params_list_get_set(sitl):
    r = gcs(sitl, "param", "set", "WP_RADIUS_M", "0.75")
    assert (r.returncode, r.stdout.split()) == (0, ["WP_RADIUS_M", "0.75"])
    r = gcs(sitl, "param", "get", "WP_RADIUS_M")
    assert r.stdout.split() == ["WP_RADIUS_M", "0.75"]
    r = gcs(sitl, "param", "list")
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert r.returncode == 0 and names[0] == "CTRL_TYPE" and "LQR_Q_YAW" in names and "ORIGIN_LON" in names


def test_mission_upload_download_round_trip(sitl, tmp_path):
    plan = tmp_path / "plan.txt"
    plan.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t0\t1\n"
        "1\t0\t3\t16\t5\t0.5\t0\t0\t47.0000100\t8.0000200\t-3\t1\n"
        "2\t0\t1\t16\t0\t0\t0\t90\t2.5\t-1.25\t4\t1\n"
    )
    r = gcs(sitl, "mission", "upload", str(plan))
    assert (r.returncode, r.stdout.strip()) == (0, "uploaded 3 items")
    back = tmp_path / "back.txt"
    r = gcs(sitl, "mission", "download", str(back))
    assert r.returncode == 0
    rows = [line.split("\t") for line in back.read_text().splitlines()[1:]]
    assert [float(v) for v in rows[1][4:11]] == pytest.approx([5, 0.5, 0, 0, 47.00001, 8.00002, -3])
    assert [float(v) for v in rows[2][4:11]] == pytest.approx([0, 0, 0, 90, 2.5, -1.25, 4])
    assert rows[1][1] == "1"  # the first waypoint after ArduPilot's home item is current


def test_udpout_to_the_autopilots_own_port_is_answered():
    """`--connect udpout:` to the autopilot's --gcs-listen-port: the CLI writes first (a TIMESYNC request, no
    heartbeat that would start a GCS failsafe when it exits), so the autopilot learns where to answer."""
    listen = free_udp_port()
    with Sitl(autopilot_args=("--gcs-listen-port", str(listen))) as sitl:
        with ground_station(sitl.gcs_port):  # the state flows: the vehicle has a position to tell
            pass
        r = subprocess.run(
            [sys.executable, "-m", "gcs", "--connect", f"udpout:127.0.0.1:{listen}", "status"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert r.returncode == 0, r.stderr
    assert "position NED" in r.stdout
