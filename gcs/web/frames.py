"""The one place where world NED and body FRD meet the viewer's frame.

viser draws in a right-handed frame with +z up. The viewer frame here is ENU: x east, y north, z up, so the
seabed grid lies in the viewer's xy plane and north points "up" on the screen's map. The rotation from NED to
ENU swaps x and y and flips z; it is proper (det +1), a half turn about (1, 1, 0)/√2, so a body-FRD mesh drawn
with attitude q_view = q_ned_to_enu ⊗ q_body_to_ned lands the right way up.
"""

import math

import numpy as np

from sim.model.kinematics import rotation_from_quat

__all__ = [
    "NED_TO_VIEWER",
    "attitude_to_viewer",
    "position_from_viewer",
    "position_to_viewer",
    "vector_to_viewer",
    "yaw_from_viewer",
    "yaw_to_viewer",
]

NED_TO_VIEWER = np.array(
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
)  # p_enu = NED_TO_VIEWER @ p_ned
_Q_NED_TO_VIEWER = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])  # [w, x, y, z] of NED_TO_VIEWER


def position_to_viewer(pos_ned_m) -> np.ndarray:
    """A world NED position [m] (3,) or positions (k, 3) in the viewer frame [m]."""
    p = np.asarray(pos_ned_m, float)
    return p[..., [1, 0, 2]] * np.array([1.0, 1.0, -1.0])


vector_to_viewer = position_to_viewer  # free vectors (velocities, forces) rotate the same way


def position_from_viewer(pos_viewer_m) -> np.ndarray:
    """A viewer-frame position [m] back in world NED [m] (the map is its own inverse)."""
    return position_to_viewer(pos_viewer_m)


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def attitude_to_viewer(quat_body_to_ned) -> np.ndarray:
    """The viewer-frame orientation [w, x, y, z] of a body FRD node whose attitude is quat (body → NED)."""
    return _quat_multiply(_Q_NED_TO_VIEWER, np.asarray(quat_body_to_ned, float))


def yaw_to_viewer(yaw_rad: float) -> np.ndarray:
    """The viewer-frame orientation of a heading ψ [rad] (level attitude)."""
    return attitude_to_viewer([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def yaw_from_viewer(wxyz_viewer) -> float:
    """The NED heading ψ [rad] of a viewer-frame orientation (the target gizmo's): where its x axis points."""
    R_viewer = rotation_from_quat(np.asarray(wxyz_viewer, float))
    forward_ned = NED_TO_VIEWER.T @ R_viewer[:, 0]
    return math.atan2(forward_ned[1], forward_ned[0])
