"""The autopilot's side of the HIL link: one control step per state frame from the sim, answered at once.

Each new `ODOMETRY` (world NED position, attitude quaternion body FRD → NED, body FRD velocities, `time_usec`
= sim time) becomes the 12-state of one `AutopilotCore.control_step`; the thruster commands go back as
`HIL_ACTUATOR_CONTROLS` stamped with the same time (controls = thrust_n / rating_n, mode = CUSTOM_MODE_ENABLED
| SAFETY_ARMED when armed, flags = lockstep). A frame the sim resent (same time) gets the same answer again
without stepping the controller, so lost datagrams change nothing; a time that goes backwards means the sim
restarted (`plant_reset`). While no state arrives the link says hello (`HEARTBEAT`) so a restarted sim learns
where to send, and after `link_timeout_s` of silence it raises the core's sim-link failsafe.

The frame's second datagram, `HIL_SENSOR` (what the simulated IMU and depth sensor measured), goes to the core
as a `SensorReading` (`AutopilotCore.set_sensors`) for the telemetry; only the one of the frame last stepped
(same time) is taken, so an early or late copy never replaces it. No HIL_SENSOR taken for SENSOR_TIMEOUT_S
(and at least LINK_TIMEOUT_FRAME_PERIODS frame periods) makes the reading stale: the core's is then None.
See docs/sitl.md.
"""

import collections
import contextlib
import logging
import math
import socket
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.app import Component
from autopilot.core import AutopilotCore
from sim.model.kinematics import euler_floats_from_quat
from sim.wire.datagram import pack, parse_datagram
from sim.wire.fastpath import (
    ACTUATOR_CONTROLS,
    ACTUATOR_MODE,
    ACTUATOR_TIME,
    HIL_ACTUATOR_CONTROLS,
    HIL_SENSOR,
    ODOMETRY,
    ODOMETRY_FRAMES,
    ODOMETRY_POSE,
    ODOMETRY_TIME,
    SENSOR_TIME,
)
from sim.wire.sensor_reading import SensorReading

HELLO_PERIOD_S = 0.1  # wall time between hellos while the sim is silent
LINK_TIMEOUT_FRAME_PERIODS = 3.0  # a slow-paced sim (1 Hz in real time) is not a lost one
SENSOR_TIMEOUT_S = 0.5  # ArduPilot's BARO_TIMEOUT_MS: no reading for 0.5 s makes a sensor unhealthy
TIMING_SAMPLES = 65536  # control periods kept for the exit summary
ACTUATOR_CHANNELS = 16

log = logging.getLogger(__name__)


def x12_from_odometry(values) -> np.ndarray:
    """The controllers' 12-state [x, y, z, φ, θ, ψ, u, v, w, p, q, r] of ODOMETRY's wire values
    (`sim.wire.fastpath`; nan if not a state in world NED / body FRD)."""
    x, y, z, qw, qx, qy, qz, *nu = values[ODOMETRY_POSE]
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    frames = values[ODOMETRY_FRAMES[0]], values[ODOMETRY_FRAMES[1]]
    if frames != (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD) or not norm > 0:
        return np.full(12, np.nan)
    return np.array([x, y, z, *euler_floats_from_quat(qw / norm, qx / norm, qy / norm, qz / norm), *nu])


class ControlTiming:
    """Wall-clock periods between control steps and the process's CPU time, for the exit summary."""

    def __init__(self):
        self.periods_s: collections.deque[float] = collections.deque(maxlen=TIMING_SAMPLES)
        self._last_s: float | None = None
        self._start_s = time.monotonic()
        self._start_cpu_s = time.process_time()

    def step(self, now_s: float) -> None:
        if self._last_s is not None:
            self.periods_s.append(now_s - self._last_s)
        self._last_s = now_s

    def summary(self) -> str:
        wall_s = time.monotonic() - self._start_s
        cpu_s = time.process_time() - self._start_cpu_s
        text = f"cpu {cpu_s:.2f} s in {wall_s:.2f} s ({100 * cpu_s / max(wall_s, 1e-9):.1f} %)"
        if len(self.periods_s) < 2:
            return text
        p = np.array(self.periods_s)
        jitter = np.abs(p - p.mean())
        return (
            f"control period mean {1e3 * p.mean():.3f} ms, "
            f"jitter p50 {1e3 * np.percentile(jitter, 50):.3f} ms "
            f"p99 {1e3 * np.percentile(jitter, 99):.3f} ms over {len(p)} steps; " + text
        )


class HilLink(Component):
    """The HIL link component of the autopilot process.

    Parameters
    ----------
    core : the autopilot it feeds
    sim_address : (host, port) where the sim listens
    on_control_step : called with now_s right after each control step (`App.after_control_step`)
    local_address : where to bind (port 0: any free port)
    system_id : MAVLink system id of our messages
    link_timeout_s : silence of the sim that raises the failsafe [s of wall time], at least
        LINK_TIMEOUT_FRAME_PERIODS times the last period between frames
    on_first_frame : requests to make once a state is known (e.g. arm on start); the first frame is then
        stepped again, so its answer already comes from the armed controller
    """

    def __init__(
        self,
        core: AutopilotCore,
        sim_address: tuple[str, int],
        on_control_step,
        local_address: tuple[str, int] = ("127.0.0.1", 0),
        system_id: int = 1,
        link_timeout_s: float = 0.5,
        on_first_frame=None,
    ):
        self.core = core
        self.sim_address = (socket.gethostbyname(sim_address[0]), sim_address[1])
        self._on_control_step = on_control_step
        self._on_first_frame = on_first_frame
        self.link_timeout_s = link_timeout_s
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(local_address)
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
        self._mav.robust_parsing = True
        self._rating_n = core.vehicle.thrusters.rating_n
        self._no_thrust = np.zeros(core.vehicle.thrusters.count)
        self._actuators = HIL_ACTUATOR_CONTROLS.values_of(
            mavlink.MAVLink_hil_actuator_controls_message(
                0, [0.0] * ACTUATOR_CHANNELS, 0, mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
            )
        )
        self._thruster_controls = slice(
            ACTUATOR_CONTROLS.start, ACTUATOR_CONTROLS.start + len(self._rating_n)
        )
        self._hello = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
        )
        self._answer = b""
        self._last_time_usec: int | None = None
        self._last_frame_s: float | None = None
        self._last_sensor_s: float | None = None  # when the last HIL_SENSOR was taken
        self._frame_period_s = 0.0
        self._last_hello_s = -math.inf
        self._link_lost = False
        self.plant_resets = 0
        self.resent_answers = 0
        self.stale_frames = 0  # older than the last answered, not from a restart: dropped
        self._restart_usec = round(1e6 / core.vehicle.control_rate_hz)  # a restarted sim starts at or below
        self.timing = ControlTiming()

    @property
    def address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def sockets(self) -> list[socket.socket]:
        return [self._sock]

    def on_datagram(self, sock, data: bytes, addr, now_s: float) -> None:
        if addr != self.sim_address:
            return
        values = ODOMETRY.unpack(data)  # the state frame: the hot path
        if values is not None:
            self._on_state(values, now_s)
            return
        values = HIL_SENSOR.unpack(data)  # its sensors, the next datagram (after the answer went out)
        if values is not None:
            self._on_sensors(values, now_s)
            return
        for m in parse_datagram(self._mav, data):
            msg_id = m.get_msgId()  # not m.id: HIL_SENSOR has a field `id`, the sensor's
            if msg_id == mavlink.MAVLINK_MSG_ID_ODOMETRY:
                self._on_state(ODOMETRY.values_of(m), now_s)
            elif msg_id == mavlink.MAVLINK_MSG_ID_HIL_SENSOR:
                self._on_sensors(HIL_SENSOR.values_of(m), now_s)

    def on_timer(self, now_s: float) -> None:
        silent_s = math.inf if self._last_frame_s is None else now_s - self._last_frame_s
        if silent_s > HELLO_PERIOD_S and now_s - self._last_hello_s > HELLO_PERIOD_S:
            self._last_hello_s = now_s
            self._send(pack(self._mav, self._hello))
        timeout_s = max(self.link_timeout_s, LINK_TIMEOUT_FRAME_PERIODS * self._frame_period_s)
        if silent_s > timeout_s and self._last_frame_s is not None and not self._link_lost:
            self._link_lost = True
            self.core.set_sim_link(False)
        sensor_timeout_s = max(SENSOR_TIMEOUT_S, LINK_TIMEOUT_FRAME_PERIODS * self._frame_period_s)
        if self._last_sensor_s is not None and now_s - self._last_sensor_s > sensor_timeout_s:
            self._last_sensor_s = None
            self.core.set_sensors(None)

    def close(self) -> None:
        self._sock.close()

    def _on_state(self, odometry, now_s: float) -> None:
        """One state frame, ODOMETRY's wire values: step and answer, or answer again if it was resent."""
        time_usec = odometry[ODOMETRY_TIME]
        if self._last_frame_s is not None:
            self._frame_period_s = now_s - self._last_frame_s
        self._last_frame_s = now_s
        if self._link_lost:
            self._link_lost = False
            self.core.set_sim_link(True)
        if time_usec == self._last_time_usec:  # the sim resent it: our answer was lost
            self.resent_answers += 1
            self._send(self._answer)
            return
        if self._last_time_usec is not None and time_usec < self._last_time_usec:
            if time_usec > self._restart_usec:  # a late duplicate (a relay, a network): not a restart
                self.stale_frames += 1
                return
            self.plant_resets += 1
            self.core.plant_reset()
            self.core.set_sensors(None)  # of the sim's previous run
        x12 = x12_from_odometry(odometry)
        try:
            thrust_n = self.core.control_step(time_usec, x12)
            if self._on_first_frame is not None:
                self._on_first_frame()
                self._on_first_frame = None
                thrust_n = self.core.control_step(time_usec, x12)
        except Exception:  # a bug must not stop the sim's clock: this step gets zero thrust, and a traceback
            log.exception("control step at %d µs failed; answering zero thrust", time_usec)
            thrust_n = self._no_thrust
        a = self._actuators
        a[ACTUATOR_TIME] = time_usec
        a[self._thruster_controls] = (thrust_n / self._rating_n).tolist()
        a[ACTUATOR_MODE] = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.core.armed else 0
        )
        self._answer = HIL_ACTUATOR_CONTROLS.pack(self._mav, a)
        self._send(self._answer)
        self._last_time_usec = time_usec
        self.timing.step(now_s)
        self._on_control_step(now_s)

    def _on_sensors(self, values, now_s: float) -> None:
        """HIL_SENSOR's wire values: the reading of the frame last stepped; any other time is dropped."""
        if values[SENSOR_TIME] != self._last_time_usec:
            return
        self._last_sensor_s = now_s
        self.core.set_sensors(SensorReading.of_wire(values))

    def _send(self, data: bytes) -> None:
        # The sim may not be there (yet): the hellos and its resends will find us.
        with contextlib.suppress(OSError):
            self._sock.sendto(data, self.sim_address)
