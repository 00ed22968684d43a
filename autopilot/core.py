"""The autopilot's pure state machine: arming, modes, targets, missions, failsafe, and one control step.

Pure and deterministic: no sockets, no clocks, no globals. Time is only ever the sim's `time_usec` of the
state frames given to `control_step`. Every request returns a `Result` and changes nothing when it is
refused; what happens is told as events `(MAV_SEVERITY, text)` in `events`, which the links drain into
STATUSTEXT.
World NED, body FRD, SI.
"""

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from autopilot.bumpless import BumplessController, controllers_for
from autopilot.control import ControlSettings, ControlStep, make_controller
from autopilot.control.allocation import Allocator, pilot_wrench_scale
from autopilot.control.step import ZEROS_6
from autopilot.limits import DISARM, FENCE_ACTIONS, HOLD, SURFACE, SURFACE_APPROACH_M, Limits
from autopilot.modes import (
    FREE_XY,
    FREE_XYZ,
    FREE_YAW,
    HOLD_ALL,
    Setpoint,
    heading_frame,
    hydrostatic_moment,
)
from autopilot.navigation import Circle, approach, steered
from sim.model.dynamics import VehicleDynamics
from sim.model.vehicle import VehicleModel
from sim.model.x12 import DOWN, EAST, NORTH, POS, YAW
from sim.wire.names import CONTROLLERS, Mode
from sim.wire.sensor_reading import SensorReading

__all__ = ["AutopilotCore", "Result", "Target", "Waypoint"]

# MAV_SEVERITY of the events
CRITICAL, WARNING, NOTICE, INFO = 2, 4, 5, 6
CONTROLLER_FAULT = "controller fault"  # what a raising or non-finite controller latches until disarmed
GUIDED_VELOCITY_TIMEOUT_S = 3.0  # a velocity target moves the target this long [s of sim time], as ArduSub's
# GUIDED (GUIDED_VEL_TIMEOUT_MS): a ground station streams it to keep moving
MAX_YAW_RATE_RAD_S = math.radians(90.0)  # yaw-rate setpoints beyond are clamped to it
# An attitude target (SET_ATTITUDE_TARGET) lasts this long [s of sim time] in the modes that take it, as
# ArduSub's: GUIDED_ATTITUDE_TIMEOUT_MS (then level) and ALT_HOLD's 5 s (then the pilot's attitude, level)
ATTITUDE_TIMEOUT_S = {Mode.GUIDED: 1.0, Mode.DEPTH_HOLD: 5.0}
GUIDED_LEAN_MAX_RAD = math.radians(45.0)  # GUIDED scales roll and pitch to this tilt: ArduSub's ANGLE_MAX
# SURFACE counts as done this close below SURFACE_DEPTH: ArduSub's surface detector's 5 cm buffer. ArduSub's
# target climbs on past the surface; Tidehold's is SURFACE_DEPTH, which the vehicle nears from below
SURFACED_WITHIN_M = 0.05
DEPTH_HOLDING = (Mode.DEPTH_HOLD, Mode.POSITION_HOLD)  # ArduSub's modes that run `ModeAlthold::control_depth`
# The modes that fly to a depth: refused while it is unknown, left for MANUAL when it is lost, as ArduSub's
# altitude-requiring modes (`Sub::set_mode`, `Sub::failsafe_sensors_check`; SURFACE is left too, and can be
# entered again: it then pushes up at SFC_NOBARO_THST, ArduSub's `nobaro_mode`)
NEEDS_DEPTH = (Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.GUIDED, Mode.AUTO, Mode.CIRCLE)
EVENTS_KEPT = 100  # events and reached seqs nobody drained are dropped, oldest first


@dataclass(frozen=True)
class Result:
    """The answer to a request: ok, or why it was refused (≤ 50 chars: it becomes a STATUSTEXT)."""

    ok: bool
    reason: str = ""


@dataclass(frozen=True)
class Target:
    """A hover setpoint: position in world NED [m] (3,) and heading [rad]."""

    pos_ned_m: np.ndarray
    yaw_rad: float


@dataclass(frozen=True)
class Waypoint:
    """A hover waypoint of a mission, local NED.

    pos_ned_m : (3,) [m]; yaw_rad : heading [rad], nan to keep the yaw it has when the waypoint starts;
    hold_s : time to hold once reached [s of sim time] (MAV_CMD_NAV_WAYPOINT param1);
    acceptance_radius_m : reached within this distance [m] (param2; 0 = the core's default);
    speed_m_s : the speed over ground from this waypoint on (DO_CHANGE_SPEED; nan: unchanged, inf: none)
    """

    pos_ned_m: np.ndarray
    yaw_rad: float
    hold_s: float = 0.0
    acceptance_radius_m: float = 0.0
    speed_m_s: float = math.nan


OK = Result(True)


def _vector(values, n: int) -> np.ndarray | None:
    """`values` as a finite float array of shape (n,), or None when it is not one."""
    try:
        v = np.array(values, float)
    except (TypeError, ValueError):
        return None
    return v if v.shape == (n,) and np.all(np.isfinite(v)) else None


def _number(value) -> float | None:
    """`value` as a float (nan allowed), or None when it is not a real number."""
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _checked_waypoint(wp: Waypoint) -> Waypoint:
    """`wp` with its numbers as floats; ValueError when one is out of its domain."""
    pos = _vector(getattr(wp, "pos_ned_m", None), 3)
    fields = ("yaw_rad", "hold_s", "acceptance_radius_m", "speed_m_s")
    yaw, hold, radius, speed = (_number(getattr(wp, f, None)) for f in fields)
    if pos is None or yaw is None or math.isinf(yaw):
        raise ValueError("position or yaw not finite")
    if hold is None or not hold >= 0:  # inf: hold for ever (NAV_LOITER_UNLIM)
        raise ValueError("hold time must be ≥ 0")
    if radius is None or not 0 <= radius < math.inf:
        raise ValueError("acceptance radius must be ≥ 0")
    if speed is None or speed <= 0:
        raise ValueError("speed must be > 0")
    return Waypoint(pos, yaw, hold, radius, speed)


class AutopilotCore:
    """One vehicle's autopilot: feed it state frames with `control_step`, ask it things with the requests.

    Parameters
    ----------
    vehicle : the preset whose nominal model the controllers use and whose thrusters are commanded
    controller : one of `autopilot.control.CONTROLLERS`
    settings : controller tuning (default: `ControlSettings.for_vehicle(vehicle)`)
    blend_s : crossfade time of a controller or settings switch [s of sim time]; 0 switches at once
    default_acceptance_radius_m : a waypoint's acceptance radius when it gives 0 [m] (param WP_RADIUS)
    depth_rate_m_s : DEPTH_HOLD's target depth rate at full pilot z [m/s]

    A state frame whose depth (z) alone is NaN, MAVLink's unknown, is a failed depth sensor, not a non-finite
    state: the last known depth stands in for it in `x12` (held, never flown to), `depth_known` is False, and
    the depth modes are refused or left as ArduSub does; SURFACE then pushes up with a fixed thrust.
    """

    def __init__(
        self,
        vehicle: VehicleModel,
        controller: str,
        settings: ControlSettings | None = None,
        blend_s: float = 1.0,
        default_acceptance_radius_m: float = 0.5,
        depth_rate_m_s: float = 0.5,
    ):
        self.vehicle = vehicle
        self.settings = settings or ControlSettings.for_vehicle(vehicle)
        if controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {controller!r}; choose from {', '.join(CONTROLLERS)}")
        self.controller_name = controller
        self._control = BumplessController(controllers_for(vehicle, self.settings)[controller])
        self._allocator = Allocator(vehicle.thrusters)
        self._pilot_scale = pilot_wrench_scale(vehicle)
        self.blend_s = float(blend_s)
        self.default_acceptance_radius_m = float(default_acceptance_radius_m)
        self.depth_rate_m_s = float(depth_rate_m_s)
        # checked on every target and mission (autopilot/limits.py), the surface the preset's; params set them
        self.limits = Limits(surface_depth_m=vehicle.surface_depth_m)
        self.speed_m_s = math.inf  # GUIDED and AUTO's speed over ground (WP_SPD, DO_CHANGE_SPEED)
        self.pilot_speed_m_s = 1.0  # POSITION_HOLD: the held position's speed at full stick (PILOT_SPEED)
        self.circle_radius_m, self.circle_rate_rad_s = 10.0, math.radians(3.0)  # CIRCLE_RADIUS, CIRCLE_RATE
        # SURFACE without depth: this % of the full upward thrust (SFC_NOBARO_THST; ArduSub's default, 10 %)
        self.surface_nobaro_thrust_pct = 10.0
        self.skip_depth_check = False  # arm without a healthy depth sensor (ARMING_SKIPCHK's Barometer bit)
        self.surface_done_mode: Mode | None = None  # SURFACE hands over to it at the surface (the identity's)

        self.armed = False
        self.mode = Mode.POSITION_HOLD
        self.target = Target(np.zeros(3), 0.0)
        self.failsafe: str | None = None
        self.time_usec = 0
        self.x12 = np.full(12, np.nan)
        self.sensors: SensorReading | None = None  # the simulated sensors' fresh reading (`set_sensors`)
        self._finite = False  # whether x12 is all finite (control_step, which alone sets x12, keeps it)
        self.depth_known = True  # False while the state frames' depth is unknown (its sensor failed)
        self._nobaro = False  # SURFACE entered without a depth: a fixed thrust up (ArduSub's `nobaro_mode`)
        self.last_step: ControlStep | None = None
        self.thrust_n = np.zeros(vehicle.thrusters.count)
        self.mission: list[Waypoint] = []
        self.mission_current = 0
        self.events: deque[tuple[int, str]] = deque(maxlen=EVENTS_KEPT)
        self.mission_reached: deque[int] = deque(maxlen=EVENTS_KEPT)  # seqs for MISSION_ITEM_REACHED
        self.manual_input = np.zeros(4)  # pilot x, y, z, r in -1..1 (FRD: forward, right, down, yaw right)

        self._frames = 0
        self._reached_usec: int | None = None  # when the current waypoint was reached
        self._mission_done = False
        self._hold_target: Target | None = None  # the target of the hold modes' setpoint `_hold`
        self._hold: Setpoint | None = None
        self._breach: str | None = None  # the fence limit the vehicle is outside (reported once)
        self._carrot: np.ndarray | None = None  # GUIDED/AUTO's setpoint on its way to the target
        self._circle: tuple[Circle, float] | None = None  # CIRCLE's circle and angle on it
        # GUIDED's target velocity [m/s] and yaw rate [rad/s], until [usec]
        self._velocity: tuple[np.ndarray, float, int] | None = None
        self._attitude: tuple[float, float, int] | None = None  # attitude target: roll, pitch, until [usec]
        self._restoring = VehicleDynamics(vehicle).restoring_force  # g(η) of the controllers' model

    # ---- the control loop -------------------------------------------------------------------------------

    def control_step(self, time_usec: int, x12: np.ndarray) -> np.ndarray:
        """One control step on the state frame x12 (12,) at sim time time_usec; returns thrust_n (n,) [N].

        Zero thrust, and the controller's memory not advanced, when disarmed, in failsafe or on a non-finite
        state (a NaN depth alone is an unknown depth: the last known one stands in). Whatever is sent, the
        controller hears it (`applied`): every frame, so it knows the steps it did not make.
        """
        dt_s = max(time_usec - self.time_usec, 0) * 1e-6 if self._frames else 0.0
        was_finite = self._finite
        frame = np.array(x12, float).reshape(12)
        # in floats: np.isfinite and its reduction cost several times more on 12 values
        values = frame.tolist()
        finite = all(map(math.isfinite, values))
        if not finite and math.isnan(values[DOWN]) and was_finite:
            values[DOWN] = float(self.x12[DOWN])  # the last known depth, held
            if all(map(math.isfinite, values)):  # the depth alone unknown: its sensor failed
                frame[DOWN], finite = values[DOWN], True
                self._depth_lost()
        elif finite and not self.depth_known:
            self.depth_known = True  # back: as ArduSub, the modes it left are not entered again
        self.time_usec, self.x12 = int(time_usec), frame
        self._frames += 1
        self.last_step = None
        self._finite = finite
        if self.armed and was_finite and not finite:
            self._event(CRITICAL, "State not finite: thrusters stopped")
        self.thrust_n = self._thrust(dt_s, finite)
        self._control.applied(self.thrust_n)
        return self.thrust_n

    def _depth_lost(self) -> None:
        """The depth sensor failed (ArduSub's `failsafe_sensors_check`): said once, and a mode that flies to a
        depth, or SURFACE, is left for MANUAL."""
        if not self.depth_known:
            return
        self.depth_known = False
        self._event(CRITICAL, "Depth sensor error!")
        if self.mode in NEEDS_DEPTH or self.mode is Mode.SURFACE:
            self.set_mode(Mode.MANUAL)

    def _thrust(self, dt_s: float, finite: bool) -> np.ndarray:
        """This frame's thrust: zero when disarmed, in failsafe, on a non-finite state or controller fault."""
        if not self.armed or self.failsafe is not None or not finite:
            self._stop_thrusters()
            return self.thrust_n
        self._check_fence()
        if not self.armed:  # the fence action disarmed
            return self.thrust_n
        try:
            thrust_n = self._command(dt_s)
        except Exception as error:  # a controller fault must stop the thrusters, never the loop
            self._controller_fault(f"raised {error.__class__.__name__}")
            return self.thrust_n
        if not all(map(math.isfinite, thrust_n.tolist())):
            self._controller_fault("output not finite")
            return self.thrust_n
        return thrust_n

    def _command(self, dt_s: float) -> np.ndarray:
        """The thrust of this step: the mode's setpoint through the controller, or the pilot's wrench."""
        setpoint = self._tilted(self._setpoint(dt_s))
        if setpoint is None:  # MANUAL: the pilot's wrench alone
            tau = self._pilot_wrench()
        else:
            x_h, ref_h = heading_frame(self.x12, setpoint, self.settings.position_leash_m)
            self.last_step = self._control.step(self.time_usec, x_h, ref_h)
            tau = self.last_step.tau
            if setpoint.wrench_ff is not ZEROS_6:  # the hold modes' setpoints add no pilot wrench
                tau = tau + setpoint.wrench_ff
            if setpoint.roll_rad or setpoint.pitch_rad:  # less what `coc` takes from its disturbance estimate
                moment = hydrostatic_moment(self._restoring, self.x12, x_h)
                tau = tau + (1.0 - self.last_step.weight) * moment
            near_surface_m = self.limits.surface_depth_m + SURFACE_APPROACH_M
            if self.mode in DEPTH_HOLDING and self.x12[DOWN] < near_surface_m:
                tau = self._upward_limited(tau)
        return self._allocator.allocate(tau)

    def _upward_limited(self, tau: np.ndarray) -> np.ndarray:
        """tau with its upward heave force (body -z) no more than SURFACE_MAX_THR's share allows here."""
        most_up_n = self.limits.upward_thrust_share(float(self.x12[DOWN])) * self._pilot_scale[2]
        if tau[2] >= -most_up_n:
            return tau
        limited = np.array(tau, float)
        limited[2] = -most_up_n
        return limited

    def _controller_fault(self, what: str) -> None:
        """Latched until disarmed: zero thrust, and arming refused while it lasts."""
        self._stop_thrusters()
        if self.failsafe is None:
            self.failsafe = CONTROLLER_FAULT
            self._event(CRITICAL, f"Failsafe: controller {what}"[:50])

    def _check_fence(self) -> None:
        """A breach (a current pushed the vehicle out) runs FENCE_ACTION once, and is reported."""
        breach = self.limits.breach(self.x12[POS])
        if breach == self._breach:
            return
        self._breach = breach
        if breach is None:
            self._event(NOTICE, "Fence: back inside")
            return
        action = self.limits.action
        self._event(CRITICAL, f"Fence breach: {breach}, {FENCE_ACTIONS.get(action, 'report only')}")
        if action == DISARM:
            self.disarm()
        elif action in (HOLD, SURFACE):
            self.set_mode(Mode.POSITION_HOLD)
            pos = self.limits.inside(self.x12[POS])
            if action == SURFACE:
                pos[2] = self.limits.surface_depth_m
            self.target = Target(pos, float(self.x12[YAW]))

    def plant_reset(self) -> None:
        """The sim restarted (its time went backwards): clear the controller's memory and the hold timer."""
        self._control.reset()
        self._reached_usec = None
        self._velocity = self._attitude = None  # their expiry was on the old clock

    def set_sim_link(self, alive: bool) -> None:
        """The HIL link's health: losing it raises the failsafe (zero thrust), its return clears it."""
        if not alive and self.failsafe is None:
            self.failsafe = "sim link lost"
            self._stop_thrusters()
            self._event(CRITICAL, "Failsafe: sim link lost")
        elif alive and self.failsafe == "sim link lost":
            self.failsafe = None
            self._event(NOTICE, "Failsafe cleared: sim link back")

    def set_sensors(self, reading: SensorReading | None) -> None:
        """What the simulated sensors measured at the state frame last stepped (the HIL link's HIL_SENSOR), or
        None while the link has no fresh one. For the telemetry and the sensors' health only: the
        controllers fly the state frames."""
        self.sensors = reading

    @property
    def target_tilt_rad(self) -> tuple[float, float]:
        """The attitude target's roll and pitch [rad] while one lasts (`set_attitude_target`), else level."""
        return (0.0, 0.0) if self._attitude is None else self._attitude[:2]

    # ---- requests ---------------------------------------------------------------------------------------

    def arm(self) -> Result:
        """Arm after the pre-arm checks: state frames received, sim link alive, state finite, depth known
        (`depth_prearm_ok`, the one check ARMING_SKIPCHK can skip; the others are mandatory)."""
        if self.armed:
            return OK
        if not self._frames:
            return self._refuse("Arm: no state from the sim yet")
        if self.failsafe is not None:
            return self._refuse(f"Arm: {self.failsafe}")
        if not np.all(np.isfinite(self.x12)):
            return self._refuse("Arm: state not finite")
        if not self.depth_prearm_ok:
            return self._refuse("Arm: depth sensor not healthy")
        self.armed = True
        self._control.reset()
        self._enter(self.mode)
        self._event(INFO, "Armed")
        return OK

    @property
    def depth_prearm_ok(self) -> bool:
        """ArduPilot's barometer pre-arm check passes: a depth known, or the check skipped."""
        return self.depth_known or self.skip_depth_check

    def disarm(self) -> Result:
        """Disarm (always allowed): zero thrust at once."""
        if self.armed:
            self.armed = False
            self._stop_thrusters()
            self._event(INFO, "Disarmed")
        if self.failsafe == CONTROLLER_FAULT:
            self.failsafe = None
            self._control.reset()
            self._event(NOTICE, "Failsafe cleared: disarmed")
        return OK

    def set_mode(self, mode: Mode) -> Result:
        """Switch mode; AUTO needs a mission. POSITION_HOLD and GUIDED hold where the vehicle is."""
        if not isinstance(mode, Mode):
            return self._refuse(f"Unknown mode {mode!r}"[:50])
        if mode is Mode.AUTO and not self.mission:
            return self._refuse("AUTO: no mission loaded")
        if mode is self.mode:
            return OK
        if mode in NEEDS_DEPTH and not self.depth_known:  # ArduSub's `control_check_barometer` says why
            self._event(WARNING, "Depth sensor error.")
            return self._refuse(f"Mode change failed: {mode.value} need depth")
        if self.mode is Mode.MANUAL:
            self._control.reset()  # it did not run in MANUAL: its memory is stale
        self.mode = mode
        self._enter(mode)
        self._event(INFO, f"Mode {mode.value}")
        return OK

    def set_target(self, target: Target) -> Result:
        """A new hover target (GUIDED only, finite values); it ends a velocity target, as a position target
        ends ArduSub's velocity control. The controller's memory carries over."""
        if self.mode is not Mode.GUIDED:
            return self._refuse("Target refused: not in GUIDED")
        pos = _vector(getattr(target, "pos_ned_m", None), 3)
        yaw = _number(getattr(target, "yaw_rad", None))
        if pos is None or yaw is None or not math.isfinite(yaw):
            return self._refuse("Target refused: not finite")
        reason = self.limits.setpoint_refusal(pos, self.x12[POS])
        if reason is not None:
            return self._refuse(f"Target refused: {reason}"[:50])
        self.target = Target(pos, yaw)
        self._velocity = None
        return OK

    def set_target_velocity(
        self,
        vel_ned_m_s: np.ndarray,
        yaw_rad: float,
        yaw_rate_rad_s: float = 0.0,
        duration_s: float = GUIDED_VELOCITY_TIMEOUT_S,
    ) -> Result:
        """Move the GUIDED target at vel_ned_m_s (3,) [m/s, world NED], clamped to the limits' speed, and turn
        its heading from yaw_rad at yaw_rate_rad_s [rad/s, clockwise from above positive], clamped to
        MAX_YAW_RATE_RAD_S, for duration_s of sim time from now (a new one starts it again): a velocity
        setpoint's GUIDED_VELOCITY_TIMEOUT_S, an attitude target's climb its ATTITUDE_TIMEOUT_S. The target
        stops at the limits; zero holds it. A mode change or a new target ends it."""
        if self.mode is not Mode.GUIDED:
            return self._refuse("Velocity refused: not in GUIDED")
        vel = _vector(vel_ned_m_s, 3)
        yaw, yaw_rate = _number(yaw_rad), _number(yaw_rate_rad_s)
        if vel is None or yaw is None or yaw_rate is None or not math.isfinite(yaw + yaw_rate):
            return self._refuse("Velocity refused: not finite")
        self.target = Target(self.target.pos_ned_m, yaw)
        until_usec = self.time_usec + round(duration_s * 1e6)
        yaw_rate = min(max(yaw_rate, -MAX_YAW_RATE_RAD_S), MAX_YAW_RATE_RAD_S)
        moving = vel.any() or yaw_rate != 0.0
        self._velocity = (self.limits.clamp_velocity(vel), yaw_rate, until_usec) if moving else None
        return OK

    def set_attitude_target(self, roll_rad: float, pitch_rad: float, yaw_rad: float) -> Result:
        """Hold the attitude roll_rad, pitch_rad, yaw_rad [rad, zyx Euler angles] for ATTITUDE_TIMEOUT_S of
        sim time from now (a new one starts it again), as ArduSub's attitude targets: in GUIDED with the
        position held, the tilt scaled down to GUIDED_LEAN_MAX_RAD, then level; in DEPTH_HOLD with the depth
        and the sticks' forward and lateral force the pilot's, the pilot's yaw ignored, then level. The
        heading stays the target's afterwards. A mode change ends it."""
        if self.mode not in ATTITUDE_TIMEOUT_S:
            return self._refuse("Attitude refused: not in GUIDED or DEPTH_HOLD")
        angles = [_number(a) for a in (roll_rad, pitch_rad, yaw_rad)]
        if not all(a is not None and math.isfinite(a) for a in angles):
            return self._refuse("Attitude refused: not finite")
        roll, pitch, yaw = angles
        tilt = math.hypot(roll, pitch)
        if self.mode is Mode.GUIDED and tilt > GUIDED_LEAN_MAX_RAD:
            roll, pitch = roll * GUIDED_LEAN_MAX_RAD / tilt, pitch * GUIDED_LEAN_MAX_RAD / tilt
        self.target = Target(self.target.pos_ned_m, yaw)
        until_usec = self.time_usec + round(ATTITUDE_TIMEOUT_S[self.mode] * 1e6)
        self._attitude = (roll, pitch, until_usec)
        return OK

    def set_manual_input(self, x: float, y: float, z: float, r: float) -> Result:
        """The pilot's sticks, each in -1..1 (0 neutral): x forward, y right, z down, r yaw right (body FRD).

        They act in MANUAL, STABILIZE, DEPTH_HOLD, POSITION_HOLD and SURFACE (all but z). Refused, and the
        previous input kept, when not in range.
        """
        sticks = _vector([_number(v) for v in (x, y, z, r)], 4)
        if sticks is None or np.any(np.abs(sticks) > 1.0):
            return self._refuse("Pilot input refused: not in -1..1")
        self.manual_input = sticks
        return OK

    def set_mission(self, waypoints: list[Waypoint]) -> Result:
        """Store a mission, validated (finite positions, yaw finite or nan, hold and radius ≥ 0); starts at 0.

        An empty list clears the mission, refused while flying it in AUTO.
        """
        try:
            mission = [_checked_waypoint(wp) for wp in waypoints]
        except (TypeError, ValueError) as error:
            return self._refuse(f"Mission refused: {error}"[:50])
        for seq, wp in enumerate(mission):
            reason = self.limits.position_refusal(wp.pos_ned_m)
            if reason is not None:
                return self._refuse(f"Mission #{seq}: {reason}"[:50])
        if not mission and self.mode is Mode.AUTO:
            return self._refuse("Mission refused: in AUTO")
        self.mission = mission
        self._start_waypoint(0)
        return OK

    @property
    def mission_complete(self) -> bool:
        """Whether the mission's last waypoint has been reached and held (until it is flown again)."""
        return self._mission_done

    def set_mission_current(self, seq: int) -> Result:
        """Fly the mission from waypoint seq (0-based)."""
        if isinstance(seq, bool) or not isinstance(seq, int | np.integer) or not 0 <= seq < len(self.mission):
            return self._refuse(f"Mission item {seq} out of range"[:50])
        self._start_waypoint(int(seq))
        return OK

    def set_controller(self, name: str) -> Result:
        """Switch to controller `name` (one of CONTROLLERS), crossfading over blend_s; the same: no-op."""
        if not isinstance(name, str) or name not in CONTROLLERS:
            return self._refuse(f"Unknown controller {name!r}"[:50])
        if name == self.controller_name:
            return OK
        controller = make_controller(name, self.vehicle, self.settings)  # settings checked for all of them
        return self._switch(controller, name, self.settings, f"Controller {name}")

    def set_settings(self, settings: ControlSettings) -> Result:
        """New controller tuning: gains re-solved, crossfading over blend_s; the same: no-op."""
        if not isinstance(settings, ControlSettings):
            return self._refuse("Settings refused: not ControlSettings")
        try:
            if settings == self.settings:
                return OK
            controller = controllers_for(self.vehicle, settings)[self.controller_name]
        except (TypeError, ValueError, ArithmeticError) as error:
            return self._refuse(f"Settings refused: {error}"[:50])
        return self._switch(controller, self.controller_name, settings, "Controller settings changed")

    # ---- internals --------------------------------------------------------------------------------------

    def _event(self, severity: int, text: str) -> None:
        self.events.append((severity, text))

    def _refuse(self, reason: str) -> Result:
        self._event(WARNING, reason)
        return Result(False, reason)

    def _hold_here(self) -> None:
        if np.all(np.isfinite(self.x12)):
            self.target = Target(self.x12[POS].copy(), float(self.x12[YAW]))

    def _enter(self, mode: Mode) -> None:
        """Set up the holds of `mode` from the current state."""
        self._carrot = None
        self._velocity = self._attitude = None
        self._nobaro = mode is Mode.SURFACE and not self.depth_known
        if self._nobaro:
            self._event(WARNING, "Depth sensor error.")  # ArduSub's SURFACE asks `control_check_barometer`
        if mode is Mode.AUTO:
            self._start_waypoint(self.mission_current)
        else:
            self._hold_here()
        if mode is Mode.CIRCLE and np.all(np.isfinite(self.x12)):
            self._circle = Circle.ahead_of(self.x12, self.circle_radius_m, self.circle_rate_rad_s)

    def _start_waypoint(self, seq: int) -> None:
        self.mission_current = seq
        self._reached_usec = None
        self._mission_done = False
        if self.mode is Mode.AUTO and self.mission:
            wp = self.mission[seq]
            yaw = wp.yaw_rad if math.isfinite(wp.yaw_rad) else float(self.x12[YAW])
            self.target = Target(wp.pos_ned_m.copy(), yaw)
            if not math.isnan(wp.speed_m_s):
                self.speed_m_s = wp.speed_m_s

    def _setpoint(self, dt_s: float) -> Setpoint | None:
        """The active mode's setpoint for this step (None in MANUAL), advancing its holds and the mission."""
        if self.mode is Mode.MANUAL:
            return None
        if self.mode is Mode.AUTO:
            self._advance_mission()
        if self.mode is Mode.SURFACE and self._nobaro:
            return self._nobaro_setpoint()
        if self._surfaced():
            self.set_mode(self.surface_done_mode)  # holding the depth reached, as ArduSub's SURFACE_COMPLETE
        if self.mode is Mode.SURFACE:  # the surface's depth and the attitude held, the position the pilot's
            above = np.array([self.x12[NORTH], self.x12[EAST], self.limits.surface_depth_m])
            yaw, yawing, wrench = self._surface_sticks()
            self.target = Target(above, yaw)
            return Setpoint(self.target.pos_ned_m, yaw, FREE_XY | FREE_YAW if yawing else FREE_XY, wrench)
        if self.mode is Mode.POSITION_HOLD and self.manual_input.any():  # the sticks move the held pose
            speeds = self.pilot_speed_m_s, self.depth_rate_m_s
            moved = steered(self.target, self.manual_input, *speeds, dt_s)
            moved.pos_ned_m[2] = self.limits.depth_inside(moved.pos_ned_m[2])  # as DEPTH_HOLD's stick
            self.target = moved
        if self.mode is Mode.CIRCLE and self._circle is not None:
            circle, angle = self._circle
            self._circle = circle, angle + circle.rate_rad_s * dt_s
            self.target = Target(*circle.point(angle))
        if self._velocity is not None:
            self._move_target(dt_s)
        if self.mode in (Mode.GUIDED, Mode.AUTO) and math.isfinite(self.speed_m_s):
            carrot = self.x12[POS] if self._carrot is None else self._carrot
            self._carrot = approach(carrot, self.target.pos_ned_m, self.speed_m_s, dt_s)
            return Setpoint(self._carrot, self.target.yaw_rad, HOLD_ALL, ZEROS_6)
        self._carrot = None
        if self.mode not in (Mode.STABILIZE, Mode.DEPTH_HOLD):
            if self._hold_target is not self.target:  # built once per target, not every step
                self._hold_target = self.target
                self._hold = Setpoint(self.target.pos_ned_m, self.target.yaw_rad, HOLD_ALL, ZEROS_6)
            return self._hold
        yaw, yawing = self._pilot_heading()  # attitude held
        wrench = self._pilot_wrench()
        if self.mode is Mode.DEPTH_HOLD:  # its z stick is a depth rate, not a force
            sink_m_s = self.manual_input[2] * self.depth_rate_m_s
            depth = self.limits.depth_inside(self.target.pos_ned_m[2] + sink_m_s * dt_s)
            free, wrench[2] = FREE_XY, 0.0
        else:
            depth, free = self.x12[DOWN], FREE_XYZ
        self.target = Target(np.array([self.x12[NORTH], self.x12[EAST], depth]), yaw)
        return Setpoint(self.target.pos_ned_m, yaw, free | FREE_YAW if yawing else free, wrench)

    def _surfaced(self) -> bool:
        """SURFACE (with a depth) has reached the surface and hands over to `surface_done_mode`."""
        return (
            self.mode is Mode.SURFACE
            and self.surface_done_mode is not None
            and self.x12[DOWN] < self.limits.surface_depth_m + SURFACED_WITHIN_M
        )

    def _nobaro_setpoint(self) -> Setpoint:
        """SURFACE without depth, ArduSub's nobaro SURFACE: ArduSub's fixed throttle 0.5 + SFC_NOBARO_THST ·
        0.005 as the pilot's throttle (MANUAL's and STABILIZE's scale: 1 full up, 0.5 none), attitude level
        at the held heading, the position and the depth free (their error zero: no depth to fly to); the
        pilot's surge, sway and yaw as in SURFACE with a depth (`_surface_sticks`)."""
        yaw, yawing, wrench = self._surface_sticks()
        wrench = wrench.copy()
        wrench[2] = -self.surface_nobaro_thrust_pct / 100.0 * self._pilot_scale[2]  # body z down: up is -
        self.target = Target(self.x12[POS].copy(), yaw)
        return Setpoint(self.target.pos_ned_m, yaw, FREE_XYZ | FREE_YAW if yawing else FREE_XYZ, wrench)

    def _pilot_heading(self) -> tuple[float, bool]:
        """The heading to hold under the pilot's sticks, and whether they yaw: the heading then follows the
        state, and is held where the pilot lets go (an attitude target keeps its own)."""
        yawing = self.manual_input[3] != 0.0 and self._attitude is None
        return (float(self.x12[YAW]) if yawing else self.target.yaw_rad), yawing

    def _surface_sticks(self) -> tuple[float, bool, np.ndarray]:
        """SURFACE's pilot, as ArduSub's (`ModeSurface::run`: "pilot has control for repositioning"):
        `_pilot_heading` and the wrench of the forward, lateral and yaw sticks (ZEROS_6 while they rest)."""
        yaw, yawing = self._pilot_heading()
        if not (self.manual_input[0] or self.manual_input[1] or yawing):
            return yaw, yawing, ZEROS_6
        wrench = self._pilot_wrench()
        wrench[2] = 0.0  # the depth is the mode's
        return yaw, yawing, wrench

    def _tilted(self, setpoint: Setpoint | None) -> Setpoint | None:
        """The mode's setpoint with the attitude target's roll and pitch while one lasts, else as it is."""
        if self._attitude is None:
            return setpoint
        roll, pitch, until_usec = self._attitude
        if self.time_usec > until_usec:
            self._attitude = None
            return setpoint
        if not (roll or pitch):  # a level one: the mode's setpoint itself
            return setpoint
        return dataclasses.replace(setpoint, roll_rad=roll, pitch_rad=pitch)

    def _move_target(self, dt_s: float) -> None:
        """GUIDED's velocity target moves and turns the target over the part of this step before it expires;
        at a limit (or SETPT_MAX_DIST_M from the vehicle) it stops there, and still turns."""
        vel, yaw_rate, until_usec = self._velocity
        left_s = (until_usec - self.time_usec) * 1e-6 + dt_s  # from the previous frame to the expiry
        if left_s <= dt_s:
            self._velocity = None
        moving_s = max(min(dt_s, left_s), 0.0)
        yaw = math.remainder(self.target.yaw_rad + yaw_rate * moving_s, math.tau)
        moved = self.limits.inside(self.target.pos_ned_m + vel * moving_s)
        if self.limits.jump_refusal(moved, self.x12[POS]) is not None:  # `inside`: within the other limits
            moved = self.target.pos_ned_m
        self.target = Target(moved, yaw)

    def _pilot_wrench(self) -> np.ndarray:
        """Body FRD wrench of the pilot's sticks x, y, z, r [N, N·m]."""
        x, y, z, r = self.manual_input
        return self._pilot_scale * np.array([x, y, z, 0.0, 0.0, r])

    def _advance_mission(self) -> None:
        """Reached (within the acceptance radius), held hold_s, next; after the last, hold there."""
        if self._mission_done:
            return
        seq = self.mission_current
        wp = self.mission[seq]
        if self._reached_usec is None:
            radius = wp.acceptance_radius_m or self.default_acceptance_radius_m
            if np.linalg.norm(self.x12[POS] - wp.pos_ned_m) <= radius:
                self._reached_usec = self.time_usec
                self.mission_reached.append(seq)
                self._event(INFO, f"Reached waypoint #{seq}")
        if self._reached_usec is not None and (self.time_usec - self._reached_usec) * 1e-6 >= wp.hold_s:
            if seq + 1 < len(self.mission):
                self._start_waypoint(seq + 1)
            else:
                self._mission_done = True
                self._event(NOTICE, "Mission complete")

    def _switch(self, controller, name: str, settings: ControlSettings, announcement: str) -> Result:
        """Make `controller` the active one, crossfading to it when armed."""
        self._control.switch(controller, self.blend_s if self.armed else 0.0)
        self.controller_name, self.settings = name, settings
        self._event(INFO, announcement)
        return OK

    def _stop_thrusters(self) -> None:
        self.thrust_n = np.zeros(self.vehicle.thrusters.count)
        self.last_step = None

