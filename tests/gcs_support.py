"""What the ground-station tests share: a real SITL (sim and autopilot processes on free UDP ports), raw
pymavlink clients that wait on conditions with deadlines (for the tests of the wire itself), the project's own
client (`gcs.client.VehicleLink`) for the tests that only need things done, and MAVProxy driven through its
stdin."""

import os

os.environ.setdefault("MAVLINK20", "1")  # before mavutil: MAVLink 2, common dialect
os.environ.setdefault("MAVLINK_DIALECT", "common")

import contextlib
import queue
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from pymavlink import mavutil

from autopilot.gcs_link.geodetic import Origin
from gcs.client import VehicleLink, VehicleState
from sim.wire.bus import ZenohEndpoints, decoder_for, key, open_session
from sim.wire.schemas import TRUTH_TOPIC, TruthSample

ROOT = Path(__file__).resolve().parents[1]
mavlink = mavutil.mavlink


def free_udp_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A UDP (or, with SOCK_STREAM, TCP) port the OS says is free now."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Sitl:
    """An autopilot and a sim process, streaming to two free ground-station ports (`gcs_port`, `api_port`).

    The autopilot starts first: it is the Zenoh router the sim connects to.
    """

    def __init__(
        self,
        vehicle: str = "bluerov2-heavy",
        speedup: str = "max",
        autopilot_args: tuple = (),
        scenario: str = "hover",
        sim_args: tuple = (),
    ):
        self.vehicle = vehicle
        self.gcs_port, self.api_port = free_udp_port(), free_udp_port()
        self.sim_port = free_udp_port()
        self.zenoh = f"tcp/127.0.0.1:{free_udp_port(socket.SOCK_STREAM)}"
        self._sim_args = [
            sys.executable,
            "-m",
            "sim",
            "--vehicle",
            vehicle,
            "--scenario",
            scenario,
            "--port",
            str(self.sim_port),
            "--speedup",
            speedup,
            "--zenoh-connect",
            self.zenoh,
            *sim_args,
        ]
        self.autopilot_args = list(autopilot_args)
        self.sim = self.autopilot = None

    def autopilot_command(self) -> list[str]:
        return [
            sys.executable,
            "-m",
            "autopilot",
            "--vehicle",
            self.vehicle,
            "--sim-port",
            str(self.sim_port),
            "--gcs-port",
            str(self.gcs_port),
            "--api-port",
            str(self.api_port),
            "--zenoh-listen",
            self.zenoh,
            *self.autopilot_args,
        ]

    def start(self) -> "Sitl":
        self.start_autopilot()
        self._wait_for_router()
        self.sim = spawn(self._sim_args)
        return self

    def start_autopilot(self) -> None:
        self.autopilot = spawn(self.autopilot_command())

    def _wait_for_router(self, timeout_s: float = 30.0) -> None:
        """Until the autopilot's Zenoh router accepts connections (the sim gives up if it cannot connect)."""
        host, port = self.zenoh.removeprefix("tcp/").split(":")
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                socket.create_connection((host, int(port)), timeout=0.5).close()
                return
            except OSError:
                if time.monotonic() > deadline or self.autopilot.poll() is not None:
                    raise AssertionError(f"the autopilot never listened on {self.zenoh}") from None
                time.sleep(0.05)  # polling a port: there is no event to wait on

    def stop_autopilot(self) -> str:
        """Stop the autopilot (as Ctrl-C does); returns what it wrote on stderr."""
        return stop(self.autopilot)

    def stop(self) -> None:
        for p in (self.autopilot, self.sim):
            if p is not None:
                stop(p)

    def __enter__(self) -> "Sitl":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class TrueState:
    """The sim's truth topic (`sim.truth`) heard by a Zenoh peer on a SITL's bus (`Sitl.zenoh`): the latest
    TruthSample, what the plant does whatever the vehicle knows."""

    def __init__(self, zenoh_endpoint: str, sysid: int = 1):
        self.latest: TruthSample | None = None
        self._decode = decoder_for(TruthSample).decode
        self._session = open_session(ZenohEndpoints("peer", (), (zenoh_endpoint,)))
        self._session.declare_subscriber(key(sysid, TRUTH_TOPIC), self._on_sample)

    def _on_sample(self, sample) -> None:
        self.latest = self._decode(sample.payload.to_bytes())

    def depth_m(self) -> float:
        """The plant's depth (CO's z, NED) [m] at the latest sample; AssertionError before the first."""
        assert self.latest is not None, "no truth sample heard"
        return self.latest.pos_ned_m[2]

    def __enter__(self) -> "TrueState":
        return self

    def __exit__(self, *exc) -> None:
        self._session.close()


class Launched:
    """`tidehold-sitl --headless` (the launcher with its sim and autopilot) on free ports; it starts armed in
    GUIDED, holding the scenario's target."""

    def __init__(self, vehicle: str = "bluerov2-heavy", speedup: str = "max", launcher_args: tuple = ()):
        self.gcs_port, self.api_port = free_udp_port(), free_udp_port()
        self.command = [
            sys.executable,
            "-m",
            "sim.launcher",
            "--vehicle",
            vehicle,
            "--headless",
            "--speedup",
            speedup,
            "--sim-port",
            str(free_udp_port()),
            "--gcs-port",
            str(self.gcs_port),
            "--api-port",
            str(self.api_port),
            "--zenoh-port",
            str(free_udp_port(socket.SOCK_STREAM)),
            *launcher_args,
        ]
        self.process = None

    def __enter__(self) -> "Launched":
        self.process = spawn(self.command)
        return self

    def __exit__(self, *exc) -> None:
        stop(self.process, timeout_s=20.0)


def acks(sock: socket.socket, timeout_s: float = 2.0, enough: int | None = None) -> list:
    """COMMAND_ACKs arriving on a raw socket within timeout_s, or as soon as there are `enough` (an unkeyed
    parser reads signed frames)."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    sock.settimeout(0.2)
    found = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and (enough is None or len(found) < enough):
        try:
            data = sock.recv(4096)
        except (TimeoutError, ConnectionRefusedError):  # refused: an ICMP answer to an earlier send
            continue
        found += [m for m in parser.parse_buffer(data) or [] if m.get_type() == "COMMAND_ACK"]
    return found


def spawn(command: list[str]) -> subprocess.Popen:
    """Start a child in the project root; its stderr goes to a file (`.log`): a pipe nobody reads could fill
    and block it."""
    log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (lives as long as the child; `stop` closes it)
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log, text=True)
    process.log = log
    return process


def stop(process: subprocess.Popen, timeout_s: float = 10.0) -> str:
    """Terminate `process` (kill it if it lingers) and return what it wrote on stderr."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    if process.log.closed:  # stopped before
        return ""
    with process.log:
        process.log.seek(0)
        return process.log.read()


class Client:
    """A pymavlink ground station listening on `port`; `wait` polls for a message with a deadline."""

    def __init__(
        self, port: int, source_system: int = 255, key: bytes | None = None, timeout_s: float = 30.0
    ):
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}",
            source_system=source_system,
            source_component=mavlink.MAV_COMP_ID_MISSIONPLANNER,
        )
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.mav = self.conn.mav
        self.seen: set[str] = set()
        self.statustexts: list[str] = []
        self.heartbeat = self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1, timeout_s)
        self.sysid = self.heartbeat.get_srcSystem()

    def recv(self, timeout_s: float):
        m = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if m is not None:
            self.seen.add(m.get_type())
            if m.get_type() == "STATUSTEXT":
                self.statustexts.append(m.text)
            elif m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                self.heartbeat = m
        return m

    def drain(self) -> None:
        """Read what is already waiting in the socket (messages sent while nobody listened)."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def wait(self, kind: str, condition=lambda m: True, timeout_s: float = 10.0):
        """The next `kind` message satisfying `condition`; AssertionError after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            m = self.recv(min(left, 0.2))
            if m is not None and m.get_type() == kind and condition(m):
                return m
        raise AssertionError(f"no {kind} satisfying the condition within {timeout_s} s")

    def wait_text(self, fragment: str, timeout_s: float = 5.0) -> str:
        """A STATUSTEXT containing `fragment`, among those since the last `command` (or `statustexts.clear()`)
        or arriving within timeout_s."""
        deadline = time.monotonic() + timeout_s
        while True:
            for text in self.statustexts:
                if fragment in text:
                    return text
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"no STATUSTEXT with {fragment!r} within {timeout_s} s: {self.statustexts}"
                )
            self.recv(0.2)

    def absent(self, kind: str, condition=lambda m: True, duration_s: float = 2.0) -> bool:
        """Whether no matching `kind` arrives for duration_s."""
        try:
            self.wait(kind, condition, duration_s)
        except AssertionError:
            return True
        return False

    def command(self, command: int, *params: float, timeout_s: float = 5.0):
        """COMMAND_LONG to the autopilot; its COMMAND_ACK."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.statustexts.clear()
        self.mav.command_long_send(self.sysid, 1, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s)

    def set_param(self, name: str, value: float, timeout_s: float = 10.0):
        """PARAM_SET of a float parameter; the PARAM_VALUE echo (the value kept when refused)."""
        self.mav.param_set_send(self.sysid, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout_s)

    def close(self) -> None:
        self.conn.close()


def armed_in_guided(port: int) -> Client:
    """A Client on `port`, once the vehicle streams its position, with it armed in GUIDED (ArduSub's 4)."""
    c = Client(port)
    try:
        c.wait("LOCAL_POSITION_NED", timeout_s=30)
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4).result == 0
        assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    except BaseException:
        c.close()
        raise
    return c


@contextlib.contextmanager
def ground_station(port: int) -> Iterator[Client]:
    """A raw client on `port` once the sim's state flows (the vehicle can arm); disarmed and closed after."""
    c = Client(port)
    try:
        c.wait("LOCAL_POSITION_NED", timeout_s=30)
        yield c
        c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    finally:
        c.close()


@contextlib.contextmanager
def vehicle_link(port: int, timeout_s: float = 30.0) -> Iterator[tuple[VehicleLink, VehicleState]]:
    """The project's client listening on `port`, and the vehicle it heard. No heartbeat of ours, as the raw
    clients: no GCS failsafe counts the test's silence."""
    with VehicleLink(f"udpin:127.0.0.1:{port}", heartbeat=False) as link:
        v = link.wait_vehicle(timeout_s)
        assert v is not None, f"no vehicle heard on {port} within {timeout_s} s"
        yield link, v


def armed(heartbeat) -> bool:
    return bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
# MAVProxy's defaults that the tests use; with ftp, its parameter download tries MAVFTP first as a user's does
MODULES = "mode,param,ftp,wp,arm,cmdlong,link,misc,rally,fence,log,signing"


class MavProxy:
    """mavproxy.py listening on `port`, its output collected line by line."""

    def __init__(self, port: int, cwd: Path):
        self.process = subprocess.Popen(
            [
                sys.executable,
                str(MAVPROXY),
                f"--master=udpin:127.0.0.1:{port}",
                f"--default-modules={MODULES}",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=cwd,
        )
        self._lines: queue.Queue[str] = queue.Queue()
        threading.Thread(
            target=lambda: [self._lines.put(line) for line in self.process.stdout], daemon=True
        ).start()
        self.output: list[str] = []

    def send(self, command: str) -> None:
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 10.0) -> re.Match:
        """The first line from now on matching `pattern`; AssertionError after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._lines.get(timeout=min(left, 0.2))
            except queue.Empty:
                continue
            self.output.append(line)
            if m := re.search(pattern, line):
                return m
        raise AssertionError(
            f"MAVProxy never printed /{pattern}/ in {timeout_s} s; last: {self.output[-15:]}"
        )

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:  # its module threads can ignore SIGTERM
                self.process.kill()
                self.process.wait()


# ---- the mission protocol's lists (mission, fence, rally) --------------------------------------------------

ORIGIN = Origin(47.0, 8.0, 0.0)  # the ORIGIN_* defaults
MISSION, FENCE, RALLY = 0, mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY
INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION


def list_item(
    c, seq, command, n_m, e_m, p1=0.0, frame=mavlink.MAV_FRAME_GLOBAL_INT, z=0.0, mission_type=FENCE
):
    """A fence or rally item at (n_m, e_m) from the origin."""
    lat, lon, _ = ORIGIN.to_geodetic([n_m, e_m, 0.0])
    x, y = round(lat * 1e7), round(lon * 1e7)
    return mavlink.MAVLink_mission_item_int_message(
        c.sysid, 1, seq, frame, command, 0, 0, p1, 0, 0, 0, x, y, z, mission_type
    )


def square_fence(c, first_seq, n0, e0, side_m, command=INCLUSION) -> list:
    """The four vertices of a square polygon, its south-west corner at (n0, e0)."""
    corners = [(n0, e0), (n0 + side_m, e0), (n0 + side_m, e0 + side_m), (n0, e0 + side_m)]
    return [list_item(c, first_seq + k, command, n, e, 4) for k, (n, e) in enumerate(corners)]


def upload_list(c: Client, items, mission_type: int):
    """Upload `items` as the list `mission_type`, answering each request; the final MISSION_ACK."""
    c.mav.mission_count_send(c.sysid, 1, len(items), mission_type)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        m = c.recv(0.2)
        if m is not None and m.get_type() == "MISSION_ACK" and m.mission_type == mission_type:
            return m
        if m is not None and m.get_type() == "MISSION_REQUEST_INT" and m.mission_type == mission_type:
            c.mav.send(items[m.seq])
    raise AssertionError("upload never finished")


def list_count(c: Client, mission_type: int) -> int:
    c.mav.mission_request_list_send(c.sysid, 1, mission_type)
    return c.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type).count


def download_list(c: Client, mission_type: int) -> list:
    """The stored items of the list `mission_type` (MISSION_ITEM_INT)."""
    items = []
    for seq in range(list_count(c, mission_type)):
        c.mav.mission_request_int_send(c.sysid, 1, seq, mission_type)
        answer = c.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s and m.mission_type == mission_type)
        items.append(answer)
    c.mav.mission_ack_send(c.sysid, 1, 0, mission_type)
    return items


def item_fields(items) -> list[tuple]:
    return [(i.seq, i.frame, i.command, i.param1, i.x, i.y, i.z, i.mission_type) for i in items]
