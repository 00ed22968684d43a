"""The sim's side of the HIL link: state frames out, actuator frames in, over one UDP socket (MAVLink 2).

Each step the sim sends a state frame of two datagrams, `ODOMETRY` (the state: world NED position, attitude
quaternion body FRD → NED, body FRD velocities; ground truth, or as measured with sensor noise) and then
`HIL_SENSOR` (accelerometer, gyro, pressure of the same state), both stamped with the sim time `time_usec`,
to the address the autopilot last sent from; once the depth sensor failure of `--depth-sensor-fails-at` has
happened, HIL_SENSOR carries no pressure and ODOMETRY's z is NaN. It then waits for the
`HIL_ACTUATOR_CONTROLS` stamped with the same time (lockstep), resending the state frame when none comes
within the resend timeout, so a lost datagram never deadlocks either side. Answers for another time are
dropped and counted. A `HEARTBEAT` from a new address (a restarted autopilot saying hello) makes it the peer
once the old one has gone silent, and gets the state frame at once. See docs/sitl.md.
"""

import contextlib
import math
import socket
import time
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sim.model.pressure import pressure_hpa
from sim.plant import PlantState
from sim.wire.datagram import MAX_DATAGRAM_BYTES, parse_datagram
from sim.wire.fastpath import (
    ACTUATOR_CONTROLS,
    ACTUATOR_MODE,
    ACTUATOR_TIME,
    HIL_ACTUATOR_CONTROLS,
    HIL_SENSOR,
    ODOMETRY,
    ODOMETRY_POSE,
    ODOMETRY_TIME,
    SENSOR_FIELDS_UPDATED,
    SENSOR_IMU,
    SENSOR_PRESSURE,
    SENSOR_PRESSURE_ALT,
    SENSOR_TEMPERATURE,
    SENSOR_TIME,
)
from sim.wire.lockstep_wait import PollBudget

WATER_TEMPERATURE_C = 15.0
SENSOR_FIELDS = (
    mavlink.HIL_SENSOR_UPDATED_XACC
    | mavlink.HIL_SENSOR_UPDATED_YACC
    | mavlink.HIL_SENSOR_UPDATED_ZACC
    | mavlink.HIL_SENSOR_UPDATED_XGYRO
    | mavlink.HIL_SENSOR_UPDATED_YGYRO
    | mavlink.HIL_SENSOR_UPDATED_ZGYRO
    | mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
    | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
    | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
)
# What a failed depth sensor no longer updates (the temperature is the pressure sensor's)
DEPTH_SENSOR_FIELDS = (
    mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
    | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
    | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
)
SIM_COMPONENT_ID = mavlink.MAV_COMP_ID_USER1  # the sim is not a MAVLink autopilot; any fixed id serves
PEER_TIMEOUT_S = 0.5  # an autopilot says hello every 0.1 s when it has nothing to answer: this one is gone


class StateFrameEncoder:
    """Packs a step's state frame, ODOMETRY and HIL_SENSOR datagrams, into preallocated wire values.

    From sim time depth_sensor_fails_usec on (None: never) the depth sensor has failed: HIL_SENSOR carries no
    pressure (fields_updated without its bits, the values 0) and ODOMETRY's z is NaN, MAVLink's unknown (the
    vehicle's navigation has no depth without it; its body velocities, a DVL's, stay known).
    """

    def __init__(self, system_id: int, gravity_m_s2: float, depth_sensor_fails_usec: int | None = None):
        self.depth_sensor_fails_usec = depth_sensor_fails_usec
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=SIM_COMPONENT_ID)
        self.gravity_m_s2 = gravity_m_s2
        unknown_covariance = [math.nan] + [0.0] * 20  # "NaN in the first element: unknown"
        self._odometry = ODOMETRY.values_of(
            mavlink.MAVLink_odometry_message(
                0,
                mavlink.MAV_FRAME_LOCAL_NED,
                mavlink.MAV_FRAME_BODY_FRD,
                *(0.0, 0.0, 0.0),  # x y z
                [1.0, 0.0, 0.0, 0.0],
                *[0.0] * 6,  # ν
                unknown_covariance,
                unknown_covariance,
                estimator_type=mavlink.MAV_ESTIMATOR_TYPE_NAIVE,
                quality=100,
            )
        )
        self._sensor = HIL_SENSOR.values_of(
            mavlink.MAVLink_hil_sensor_message(0, *[0.0] * 12, WATER_TEMPERATURE_C, SENSOR_FIELDS)
        )

    def odometry(self, time_usec: int, state: PlantState) -> bytes:
        """The ODOMETRY datagram of `state` at sim time time_usec [µs]: the lockstep frame."""
        o = self._odometry
        o[ODOMETRY_TIME] = time_usec
        o[ODOMETRY_POSE] = [*state.pos_ned_m.tolist(), *state.quat.tolist(), *state.nu_body.tolist()]
        if self._depth_failed(time_usec):
            o[ODOMETRY_POSE.start + 2] = math.nan  # z
        return ODOMETRY.pack(self._mav, o)

    def _depth_failed(self, time_usec: int) -> bool:
        return self.depth_sensor_fails_usec is not None and time_usec >= self.depth_sensor_fails_usec

    def sensor(self, time_usec: int, state: PlantState, specific_force_body: np.ndarray) -> bytes:
        """The HIL_SENSOR datagram: accelerometer = specific_force_body (3,) [m/s²], gyro = body rates
        [rad/s], pressure of the depth [hPa] (`sim.model.pressure`), of `state` (the measured one when the sim
        adds sensor noise)."""
        s = self._sensor
        depth_m = float(state.pos_ned_m[2])
        s[SENSOR_TIME] = time_usec
        s[SENSOR_IMU] = [*specific_force_body.tolist(), *state.nu_body[3:].tolist()]
        s[SENSOR_PRESSURE], s[SENSOR_PRESSURE_ALT] = pressure_hpa(depth_m, self.gravity_m_s2), -depth_m
        if self._depth_failed(time_usec):
            s[SENSOR_PRESSURE] = s[SENSOR_PRESSURE_ALT] = s[SENSOR_TEMPERATURE] = 0.0
            s[SENSOR_FIELDS_UPDATED] = SENSOR_FIELDS & ~DEPTH_SENSOR_FIELDS
        return HIL_SENSOR.pack(self._mav, s)


@dataclass(frozen=True)
class ActuatorFrame:
    """One HIL_ACTUATOR_CONTROLS: sim time [µs], normalised commands (n,) (thrust_n / rating_n), armed."""

    time_usec: int
    controls: np.ndarray
    armed: bool


@dataclass
class LinkCounters:
    """What the lockstep exchange saw: answers taken (and the wall time of the first), state frames resent,
    answers dropped as duplicate or stale, and as invalid (non-finite commands, or not from the peer)."""

    answered: int = 0
    first_answer_s: float | None = None
    resent: int = 0
    duplicate: int = 0
    stale: int = 0
    invalid: int = 0


class SimLink:
    """The sim's UDP endpoint of the HIL link: it listens, and learns the autopilot's address from its hello.

    Parameters
    ----------
    host, port : where to listen (port 0: any free port, see `address`)
    thruster_count : how many of HIL_ACTUATOR_CONTROLS.controls are thruster commands
    resend_timeout_s : wall time after which an unanswered state frame is sent again [s]
    poll : how long to poll for an answer before blocking (`sim.wire.lockstep_wait`; default: while it pays)
    """

    def __init__(
        self,
        host: str,
        port: int,
        thruster_count: int,
        resend_timeout_s: float = 0.02,
        poll: PollBudget | None = None,
    ):
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._mav = mavlink.MAVLink(None)
        self._mav.robust_parsing = True
        self.thruster_count = thruster_count
        self.resend_timeout_s = resend_timeout_s
        self.poll = PollBudget() if poll is None else poll
        self.peer: tuple[str, int] | None = None
        self._peer_heard_s = 0.0  # monotonic time of the peer's last valid MAVLink
        self.counters = LinkCounters()
        self._frame: list[bytes] = []  # the datagrams of the state frame awaiting its answer
        self._last_answered_usec: int | None = None

    @property
    def address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def close(self) -> None:
        self._sock.close()

    def start_frame(self, datagram: bytes) -> None:
        """Send the first datagram (ODOMETRY) of a new state frame: the autopilot steps on it."""
        self._frame = [datagram]
        self._send(datagram)

    def add_to_frame(self, datagram: bytes) -> None:
        """Send a further datagram of the state frame (HIL_SENSOR), made while the autopilot already steps."""
        self._frame.append(datagram)
        self._send(datagram)

    def await_answer(self, time_usec: int) -> ActuatorFrame:
        """Block until the actuator frame stamped time_usec arrives, resending the state frame on timeout."""
        now_s = time.monotonic()
        poll_until_s = self.poll.start(now_s)
        deadline = now_s + self.resend_timeout_s
        while True:
            received = self._receive_until(deadline, poll_until_s)
            if received is None:
                self.counters.resent += self.peer is not None
                self._send_frame()
                deadline = time.monotonic() + self.resend_timeout_s
                continue
            frame = self._receive(*received)
            if frame is None:
                continue
            if frame.time_usec == time_usec:
                self.poll.end(time.monotonic())
                self._last_answered_usec = time_usec
                self.counters.answered += 1
                if self.counters.first_answer_s is None:
                    self.counters.first_answer_s = time.monotonic()
                return frame
            if frame.time_usec == self._last_answered_usec:
                self.counters.duplicate += 1
            else:
                self.counters.stale += 1

    def _receive_until(self, deadline_s: float, poll_until_s: float) -> tuple[bytes, tuple] | None:
        """(data, addr) of the next datagram, or None when none came before the deadline (monotonic s);
        polls until poll_until_s first."""
        poll_until_s = min(poll_until_s, deadline_s)
        self._sock.setblocking(False)
        while time.monotonic() < poll_until_s:
            with contextlib.suppress(BlockingIOError):
                return self._sock.recvfrom(MAX_DATAGRAM_BYTES)
        left_s = deadline_s - time.monotonic()
        if left_s <= 0:  # a zero socket timeout would mean non-blocking, not "time is up"
            return None
        self._sock.settimeout(left_s)
        try:
            return self._sock.recvfrom(MAX_DATAGRAM_BYTES)
        except TimeoutError:
            return None

    def _send_frame(self) -> None:
        for datagram in self._frame:
            self._send(datagram)

    def _send(self, datagram: bytes) -> None:
        if self.peer is None:
            return
        # A full buffer or a vanished autopilot loses this datagram only: the resend timer tries again.
        with contextlib.suppress(OSError):
            self._sock.sendto(datagram, self.peer)

    def _receive(self, data: bytes, addr) -> ActuatorFrame | None:
        """The peer's actuator frame in `data`, if any; actuator frames from anyone else are dropped.

        A hello (HEARTBEAT) from a new address makes it the peer, and gets the state frame at once, when there
        is no peer or the peer has been silent for PEER_TIMEOUT_S: a restarted autopilot takes over, a second
        one started by mistake does not.
        """
        now_s = time.monotonic()
        values = HIL_ACTUATOR_CONTROLS.unpack(data)  # the answer: the hot path
        if values is not None:
            return self._actuator_frame(values, addr, now_s)
        frame = None
        for m in parse_datagram(self._mav, data):
            if m.id == mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
                frame = self._actuator_frame(HIL_ACTUATOR_CONTROLS.values_of(m), addr, now_s) or frame
                continue
            if addr == self.peer:
                self._peer_heard_s = now_s
            peer_gone = self.peer is None or now_s - self._peer_heard_s > PEER_TIMEOUT_S
            if m.id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and addr != self.peer and peer_gone:
                self.peer, self._peer_heard_s = addr, now_s
                self._send_frame()
        return frame

    def _actuator_frame(self, values, addr, now_s: float) -> ActuatorFrame | None:
        """The ActuatorFrame of HIL_ACTUATOR_CONTROLS wire values, if from the peer and finite."""
        if addr == self.peer:
            self._peer_heard_s = now_s
        controls = values[ACTUATOR_CONTROLS][: self.thruster_count]
        if addr != self.peer or not all(map(math.isfinite, controls)):
            self.counters.invalid += 1
            return None
        armed = bool(values[ACTUATOR_MODE] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        return ActuatorFrame(values[ACTUATOR_TIME], np.array(controls), armed)
