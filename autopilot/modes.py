"""Flight modes, and what a mode asks of the controller at one step.

A mode turns into a `Setpoint`: a pose to hold, the components of the 12-state it leaves to the pilot, and
the pilot's feed-forward wrench. The controller sees the pose error in the setpoint's heading frame
(`heading_frame`), so gains linearised at yaw 0 serve every heading; a tilted setpoint (SET_ATTITUDE_TARGET's
roll and pitch) is seen from its own attitude, so the same gains, linearised about level, serve any attitude,
upside down included. Pure functions over arrays; world NED, body FRD, SI.
"""

import math
from dataclasses import dataclass

import numpy as np

from sim.model.kinematics import down_axis_from_euler, rotation_from_euler
from sim.model.x12 import DOWN, EAST, HEAVE, NORTH, SURGE, SWAY, YAW, YAW_RATE


def _x12_mask(*indices: int) -> np.ndarray:
    """A read-only (12,) bool mask of x12 with `indices` set."""
    mask = np.zeros(12, bool)
    mask[list(indices)] = True
    mask.flags.writeable = False
    return mask


# The x12 components left to the pilot: a pilot axis frees the position (or angle) and velocity along it.
HOLD_ALL = _x12_mask()
FREE_XY = _x12_mask(NORTH, EAST, SURGE, SWAY)
FREE_XYZ = _x12_mask(NORTH, EAST, DOWN, SURGE, SWAY, HEAVE)
FREE_YAW = _x12_mask(YAW, YAW_RATE)


@dataclass(frozen=True)
class Setpoint:
    """What the active mode asks of the controller at one step.

    pos_ned_m : (3,) position to hold, world NED [m]
    yaw_rad : heading to hold [rad]; also the heading frame of the position error
    free : (12,) bool, the x12 components left to the pilot (their reference follows the state: zero error)
    wrench_ff : (6,) the pilot's feed-forward body FRD wrench, added to the controller's [N, N·m]
    roll_rad, pitch_rad : the attitude to hold with the heading [rad] (zyx Euler angles); 0, 0 is level
    """

    pos_ned_m: np.ndarray
    yaw_rad: float
    free: np.ndarray
    wrench_ff: np.ndarray
    roll_rad: float = 0.0
    pitch_rad: float = 0.0


def heading_frame(
    x12: np.ndarray, setpoint: Setpoint, leash_m: float = math.inf
) -> tuple[np.ndarray, np.ndarray]:
    """The state and the reference as the controller sees them, in the setpoint's heading frame.

    State x12' = [Rz(ψ_ref)ᵀ p, φ, θ, ψ - ψ_ref, ν] and reference [Rz(ψ_ref)ᵀ p_ref, 0, …, 0], with
    the free components of the reference set to the state's. A reference farther than `leash_m` from the
    vehicle is pulled along the line to it until it is `leash_m` away (ArduPilot's position-controller leash):
    a far setpoint is then approached as a near one would be, not with every thruster saturated, which on a
    small vehicle costs the attitude. For ψ_ref = 0 and no leash this is exactly the identity:
    ψ - ψ_ref is left unwrapped because the controllers wrap the error themselves (`tracking_error`) and
    use ψ only in periodic functions, so wrapping here would only change the last bits of their numbers.
    A tilted setpoint is then seen from its own attitude (`_tilted`).
    """
    yaw = setpoint.yaw_rad
    c, s = math.cos(yaw), math.sin(yaw)
    x_h = np.array(x12, float)
    xs = x_h.tolist()  # floats: numpy's per-call cost would dominate on these few scalars
    x, y, z = xs[0], xs[1], xs[2]
    px, py, pz = setpoint.pos_ned_m.tolist()
    hx, hy = c * x + s * y, c * y - s * x  # Rz(ψ_ref)ᵀ
    x_h[0], x_h[1], x_h[5] = hx, hy, xs[5] - yaw
    rx, ry, rz = c * px + s * py, c * py - s * px, pz
    ref_h = np.zeros(12)
    ref_h[0], ref_h[1], ref_h[2] = rx, ry, rz
    if setpoint.free is not HOLD_ALL:  # HOLD_ALL frees nothing: no masked copy
        ref_h[setpoint.free] = x_h[setpoint.free]
        rx, ry, rz = ref_h[:3].tolist()
    ox, oy, oz = rx - hx, ry - hy, rz - z
    distance = math.sqrt(ox * ox + oy * oy + oz * oz)
    if distance > leash_m:
        k = leash_m / distance
        ref_h[0], ref_h[1], ref_h[2] = hx + ox * k, hy + oy * k, z + oz * k
    if setpoint.roll_rad or setpoint.pitch_rad:
        _tilted(x12, x_h, ref_h, setpoint)
    return x_h, ref_h


def _euler_of(R: np.ndarray) -> tuple[float, float, float]:
    """zyx Euler angles (φ, θ, ψ) [rad] of a rotation matrix (Fossen eq. 2.31 solved for them)."""
    return (
        math.atan2(R[2, 1], R[2, 2]),
        -math.asin(max(-1.0, min(1.0, R[2, 0]))),
        math.atan2(R[1, 0], R[0, 0]),
    )


def _tilted(x12: np.ndarray, x_h: np.ndarray, ref_h: np.ndarray, setpoint: Setpoint) -> None:
    """The heading frame's x_h, ref_h (changed in place) seen from the setpoint's attitude: the position in
    its body axes, the vehicle's attitude relative to it (R_refᵀ R), so that the controllers, linearised
    about level, steer a tilted or upside-down vehicle as they steer a level one (a body force still moves
    it along the body axis). The linear velocities left to the pilot are those along the heading frame's
    free axes, whatever the tilt."""
    tilt = rotation_from_euler(setpoint.roll_rad, setpoint.pitch_rad, 0.0)  # reference body → heading frame
    x_h[:3], ref_h[:3] = tilt.T @ x_h[:3], tilt.T @ ref_h[:3]
    reference = rotation_from_euler(setpoint.roll_rad, setpoint.pitch_rad, setpoint.yaw_rad)
    x_h[3:6] = _euler_of(reference.T @ rotation_from_euler(*x12[3:6].tolist()))
    free = setpoint.free
    angles = free[3:6]
    ref_h[3:6][angles] = x_h[3:6][angles]
    ref_h[6:9] = tilt.T @ (free[6:9] * (tilt @ x12[6:9]))


def hydrostatic_moment(restoring_force, x12: np.ndarray, x_h: np.ndarray) -> np.ndarray:
    """(6,) body FRD wrench [N·m]: the hydrostatic restoring moment at the vehicle's attitude (x12) beyond
    the one at the attitude the controllers see (x_h, `heading_frame`), from restoring_force (the model's
    g(η) from the down axis, `VehicleDynamics.restoring_force`); moments only. Fed forward with a tilted
    setpoint, it leaves the controllers the hydrostatics of a level vehicle with the same attitude error,
    which is what their model (linearised about level, or evaluated at the angles they are given) holds;
    without it a tilt would be held off by about W·BG·sin φ / K_φ, which grows with the vehicle's BG. The net
    weight (forces) is left to them, as it is when level. Zero when x_h's roll and pitch are x12's."""
    actual = restoring_force(down_axis_from_euler(float(x12[3]), float(x12[4])))
    seen = restoring_force(down_axis_from_euler(float(x_h[3]), float(x_h[4])))
    return np.array([0.0, 0.0, 0.0, *(a - b for a, b in zip(actual[3:], seen[3:], strict=True))])
