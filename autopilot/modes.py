"""Flight modes, and what a mode asks of the controller at one step.

A mode turns into a `Setpoint`: a pose to hold, the components of the 12-state it leaves to the pilot, and
the pilot's feed-forward wrench. The controller sees the pose error in the setpoint's heading frame
(`heading_frame`), so gains linearised at yaw 0 serve every heading. Pure functions over arrays; world NED,
body FRD, SI.
"""

import math
from dataclasses import dataclass

import numpy as np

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
    """

    pos_ned_m: np.ndarray
    yaw_rad: float
    free: np.ndarray
    wrench_ff: np.ndarray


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
    return x_h, ref_h
