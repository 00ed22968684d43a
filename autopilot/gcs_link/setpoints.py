"""What the GCS asks the vehicle to do: position and attitude targets (GUIDED; attitude also in ALT_HOLD) and
the pilot's joystick.

Pure decoders from MAVLink messages to world NED targets, following ArduSub's handling
(`GCS_MAVLink_Sub.cpp`): frames LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED and BODY_FRD
(body frames rotated by the current heading, offset frames added to the current position, yaw relative only
in BODY_OFFSET_NED); position or velocity, with a yaw, or a yaw rate when no yaw is given (ArduSub's
`guided_set_yaw_state`); an acceleration only with a velocity (ArduSub's Guided_VelAccel and
Guided_PosVelAccel), and then unused. Then the link's
handlers (`MESSAGE_HANDLERS`), which give the decoded setpoints to the core: a velocity moves the GUIDED
target for the core's GUIDED_VELOCITY_TIMEOUT_S of sim time (`AutopilotCore.set_target_velocity`).
"""

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import ATTITUDE_TIMEOUT_S, Target
from autopilot.gcs_link import failsafe
from autopilot.gcs_link.geodetic import Origin
from sim.model.kinematics import euler_from_quat
from sim.model.x12 import POS, YAW
from sim.wire.mission_items import ABSOLUTE_ALT_FRAMES, RELATIVE_ALT_FRAMES
from sim.wire.names import Mode
from sim.wire.position_target import (
    ACCELERATION_IGNORE,
    POSITION_IGNORE,
    VELOCITY_IGNORE,
    YAW_IGNORE,
    YAW_RATE_IGNORE,
)

__all__ = [
    "MESSAGE_HANDLERS",
    "Command",
    "attitude_target",
    "from_global_int",
    "from_local_ned",
    "pilot_sticks",
]

BODY_FRAMES = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED, mavlink.MAV_FRAME_BODY_FRD)
OFFSET_FRAMES = (mavlink.MAV_FRAME_LOCAL_OFFSET_NED, *BODY_FRAMES)
SETPOINT_LOCAL_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, *OFFSET_FRAMES)
JOYSTICK_FULL = 1000.0
JOYSTICK_Z_NEUTRAL = 500.0
AXIS_UNUSED = 32767  # INT16_MAX: MANUAL_CONTROL's "this axis is invalid"
ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
THROTTLE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
UNIT_QUAT_TOLERANCE = 1e-3  # |q| further from 1 than this is no attitude (float32 rounding is ~1e-7)
ATTITUDE_MODES = (Mode.GUIDED, Mode.DEPTH_HOLD)  # ArduSub's GUIDED and ALT_HOLD take attitude targets


@dataclass(frozen=True)
class Command:
    """A decoded setpoint: a position to hold, or a velocity to move the target at (world NED), and a yaw.

    pos_ned_m : (3,) [m] or None; vel_ned_m_s : (3,) [m/s] or None (only one of the two is set);
    yaw_rad : heading [rad], or None to keep the target's; yaw_rate_rad_s : the heading's rate [rad/s] when
    no heading is given (None: none)
    """

    pos_ned_m: np.ndarray | None
    vel_ned_m_s: np.ndarray | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None = None


def _mask_parts(type_mask: int) -> tuple[bool, bool, bool] | str:
    """(use position, use velocity, use acceleration), or why the mask cannot be followed."""
    parts = []
    fields = (POSITION_IGNORE, "position"), (VELOCITY_IGNORE, "velocity")
    for bits, what in (*fields, (ACCELERATION_IGNORE, "acceleration")):
        if type_mask & bits not in (0, bits):
            return f"{what} must be set on all three axes"
        parts.append(type_mask & bits == 0)
    use_pos, use_vel, use_acc = parts
    if not (use_pos or use_vel):
        return "neither position nor velocity set"
    if use_acc and not use_vel:  # ArduSub takes it only as Guided_VelAccel or Guided_PosVelAccel
        return "acceleration without velocity unsupported"
    return use_pos, use_vel, use_acc


def _decode(type_mask: int, pos, vel, acc, yaw: float, yaw_rate: float) -> Command | str:
    parts = _mask_parts(type_mask)
    if isinstance(parts, str):
        return parts
    use_pos, use_vel, use_acc = parts
    pos = np.array(pos, float) if use_pos else None
    vel = np.array(vel, float) if use_vel and not use_pos else None  # position wins: a hover holds it
    acc = np.array(acc, float) if use_acc else None  # a feed-forward the hover controllers have no use for
    yaw = None if type_mask & YAW_IGNORE else float(yaw)
    # a heading with a rate is turned to as without one (ArduSub slews to it at that rate)
    yaw_rate = None if type_mask & YAW_RATE_IGNORE or yaw is not None else float(yaw_rate)
    angles = np.array([a for a in (yaw, yaw_rate) if a is not None])
    if not all(np.all(np.isfinite(v)) for v in (pos, vel, acc, angles) if v is not None):
        return "setpoint not finite"
    return Command(pos, vel, yaw, yaw_rate)


def from_local_ned(msg, x12: np.ndarray) -> Command | str:
    """SET_POSITION_TARGET_LOCAL_NED relative to the current state x12; or why it is refused."""
    if msg.coordinate_frame not in SETPOINT_LOCAL_FRAMES:
        return f"setpoint frame {msg.coordinate_frame} unsupported"
    decoded = _decode(
        msg.type_mask, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz), msg.yaw,
        msg.yaw_rate,
    )  # fmt: skip
    if isinstance(decoded, str):
        return decoded
    pos, vel, yaw = decoded.pos_ned_m, decoded.vel_ned_m_s, decoded.yaw_rad
    if msg.coordinate_frame in BODY_FRAMES:
        c, s = math.cos(x12[YAW]), math.sin(x12[YAW])
        heading = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        pos = None if pos is None else heading @ pos
        vel = None if vel is None else heading @ vel
    if pos is not None and msg.coordinate_frame in OFFSET_FRAMES:
        pos = pos + x12[POS]
    if yaw is not None and msg.coordinate_frame == mavlink.MAV_FRAME_BODY_OFFSET_NED:
        yaw += float(x12[YAW])
    return Command(pos, vel, yaw, decoded.yaw_rate_rad_s)


def from_global_int(msg, origin: Origin) -> Command | str:
    """SET_POSITION_TARGET_GLOBAL_INT (lat, lon degE7; alt AMSL or above home); or why it is refused."""
    if msg.coordinate_frame not in (*ABSOLUTE_ALT_FRAMES, *RELATIVE_ALT_FRAMES):
        return f"setpoint frame {msg.coordinate_frame} unsupported"
    decoded = _decode(
        msg.type_mask, (msg.lat_int, msg.lon_int, msg.alt), (msg.vx, msg.vy, msg.vz),
        (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate,
    )  # fmt: skip
    if isinstance(decoded, str) or decoded.pos_ned_m is None:
        return decoded
    lat, lon, alt = decoded.pos_ned_m.tolist()
    alt = alt if msg.coordinate_frame in ABSOLUTE_ALT_FRAMES else origin.alt_m + alt
    pos = origin.to_ned(lat * 1e-7, lon * 1e-7, alt)
    return Command(pos, None, decoded.yaw_rad, decoded.yaw_rate_rad_s)


def pilot_sticks(msg) -> tuple[float, float, float, float] | str:
    """MANUAL_CONTROL → (x forward, y right, z down, r yaw right) in -1..1, with ArduSub's scaling: x, y, r in
    -1000..1000, z in 0..1000 with 500 neutral and up positive. An unused axis (INT16_MAX) is neutral."""
    raw = [msg.x, msg.y, msg.z, msg.r]
    neutral = [0, 0, JOYSTICK_Z_NEUTRAL, 0]
    x, y, z, r = (n if v == AXIS_UNUSED else v for v, n in zip(raw, neutral, strict=True))
    if not (all(abs(v) <= JOYSTICK_FULL for v in (x, y, r)) and 0 <= z <= JOYSTICK_FULL):
        return "joystick input out of range"
    return (
        x / JOYSTICK_FULL,
        y / JOYSTICK_FULL,
        (JOYSTICK_Z_NEUTRAL - z) / JOYSTICK_Z_NEUTRAL,
        r / JOYSTICK_FULL,
    )


def attitude_target(msg, mode: Mode) -> tuple[float, float, float, float | None] | str:
    """SET_ATTITUDE_TARGET as ArduSub takes it in `mode`: (roll, pitch, yaw [rad], climb as a fraction
    -1..1 of full with thrust 0.5 holding the depth, or None when the thrust is ignored); or why it is
    refused. GUIDED needs attitude and thrust (`guided_set_angle`), ALT_HOLD the attitude with the thrust
    ignored (its depth stays the pilot's); the body rates are ignored, as ArduSub ignores them."""
    mask = msg.type_mask & (ATTITUDE_IGNORE | THROTTLE_IGNORE)
    if mode is Mode.GUIDED and mask:
        return "attitude and thrust must both be set"
    if mode is Mode.DEPTH_HOLD and mask != THROTTLE_IGNORE:
        return "thrust must be ignored, attitude set"
    q = np.array(msg.q, float)
    if not (np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1.0) <= UNIT_QUAT_TOLERANCE):
        return "attitude not a unit quaternion"
    roll, pitch, yaw = euler_from_quat(q / np.linalg.norm(q)).tolist()
    if mask:
        return roll, pitch, yaw, None
    if not 0.0 <= msg.thrust <= 1.0:  # NaN too; ArduSub clamps
        return "thrust not in 0..1"
    return roll, pitch, yaw, (msg.thrust - 0.5) * 2.0


# ---- the link's handlers: (link, peer, msg, now_s) ---------------------------------------------------------


def _decoded_in_guided(link, msg, now_s: float, what: str, decode):
    """decode(msg) of a setpoint for us in GUIDED; None, told why (once a second), when ignored or refused."""
    if not link.for_us(msg):
        return None
    if link.core.mode is not Mode.GUIDED:
        link.refuse(f"{what} ignored: not in {link.identity.mode_name(Mode.GUIDED)}", now_s)
        return None
    decoded = decode(msg)
    if isinstance(decoded, str):
        link.refuse(f"{what} refused: {decoded}", now_s)
        return None
    return decoded


def _position_target(link, msg) -> Command | str:
    if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
        return from_local_ned(msg, link.core.x12)
    return from_global_int(msg, link.origin)


def on_position_target(link, peer, msg, now_s: float) -> None:
    """SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT in GUIDED: a position holds, a velocity moves the target; a
    yaw rate turns it, for as long as a velocity setpoint lasts."""
    command = _decoded_in_guided(link, msg, now_s, "Setpoint", lambda m: _position_target(link, m))
    if command is None:
        return
    core = link.core
    yaw = core.target.yaw_rad if command.yaw_rad is None else command.yaw_rad
    yaw_rate = command.yaw_rate_rad_s or 0.0
    if command.pos_ned_m is not None:
        if core.set_target(Target(command.pos_ned_m, yaw)).ok and yaw_rate:
            core.set_target_velocity(np.zeros(3), yaw, yaw_rate)
    else:  # clamped to WPNAV_SPEED
        core.set_target_velocity(command.vel_ned_m_s, yaw, yaw_rate)


def on_attitude_target(link, peer, msg, now_s: float) -> None:
    """SET_ATTITUDE_TARGET in GUIDED (the attitude, and a climb rate: thrust above 0.5, up to
    PILOT_DEPTH_RATE, moves the target as a velocity setpoint does) and ALT_HOLD (the attitude, the thrust
    ignored). Told why (once a second) when ignored or refused."""
    if not link.for_us(msg):
        return
    mode = link.core.mode
    if mode not in ATTITUDE_MODES:
        names = " or ".join(link.identity.mode_name(m) for m in ATTITUDE_MODES)
        link.refuse(f"Attitude target ignored: not in {names}", now_s)
        return
    decoded = attitude_target(msg, mode)
    if isinstance(decoded, str):
        link.refuse(f"Attitude target refused: {decoded}", now_s)
        return
    roll, pitch, yaw, climb = decoded
    if climb is not None:
        up_m_s = climb * link.params.value("PILOT_DEPTH_RATE")
        link.core.set_target_velocity(np.array([0.0, 0.0, -up_m_s]), yaw, duration_s=ATTITUDE_TIMEOUT_S[mode])
    link.core.set_attitude_target(roll, pitch, yaw)


def on_manual_control(link, peer, msg, now_s: float) -> None:
    """MANUAL_CONTROL: its buttons in any mode (ArduSub identity, `buttons`), then in the pilot's modes the
    sticks, and the pilot input failsafe hears the joystick. Under the ArduSub identity only from the ground
    station SYSID_MYGCS: another system's sticks and buttons are ignored, told once a second, and do not keep
    the pilot input failsafe quiet; SYSID_MYGCS's count as its heartbeat for the GCS failsafe."""
    if msg.target != link.sysid:
        return
    my_gcs = int(link.params.value("SYSID_MYGCS"))
    if link.identity.pilot_from_my_gcs and msg.get_srcSystem() != my_gcs:
        link.refuse(f"Pilot input from {msg.get_srcSystem()} ignored: SYSID_MYGCS {my_gcs}", now_s)
        return
    if link.identity.manual_control_is_heartbeat and msg.get_srcSystem() == my_gcs:
        failsafe.gcs_heard(link, now_s)
    if link.identity.joystick_buttons:
        link.buttons.update(link.core, msg.buttons | msg.buttons2 << 16, link.params.value)
    if not link.core.mode.pilot:
        return
    sticks = pilot_sticks(msg)
    if isinstance(sticks, str):
        link.refuse(f"Pilot input refused: {sticks}", now_s)
        return
    link.core.set_manual_input(*sticks)
    link.pilot_failsafe.heard(now_s)


MESSAGE_HANDLERS = {
    "SET_POSITION_TARGET_LOCAL_NED": on_position_target,
    "SET_POSITION_TARGET_GLOBAL_INT": on_position_target,
    "SET_ATTITUDE_TARGET": on_attitude_target,
    "MANUAL_CONTROL": on_manual_control,
}
