"""Where the hold modes steer between setpoints: a carrot at a bounded speed, ArduSub's circle, and the
pilot's sticks moving a held pose.

Pure functions over arrays, world NED, SI. The carrot is the setpoint the controller is shown in GUIDED and
AUTO: it moves towards the target at WP_SPD (or DO_CHANGE_SPEED's speed) over ground, as ArduPilot's waypoint
navigator moves its intermediate target, and jumps there when no speed is set. The circle is ArduSub's
CIRCLE mode (AC_Circle): a centre CIRCLE_RADIUS ahead of the vehicle, flown round at CIRCLE_RATE facing it.
In POSHOLD the sticks move the held pose as ArduSub's do: surge and sway at PILOT_SPEED in the heading's
frame, depth at the depth rate, heading at PILOT_YAW_RATE_RAD_S.
"""

import math
from dataclasses import dataclass

import numpy as np

from sim.model.x12 import DOWN, EAST, NORTH, YAW

__all__ = ["Circle", "approach", "steered"]

PILOT_YAW_RATE_RAD_S = math.radians(45.0)  # full yaw stick in POSHOLD (ArduSub's ACRO_YAW_P-like default)


def approach(carrot_ned_m: np.ndarray, goal_ned_m: np.ndarray, speed_m_s: float, dt_s: float) -> np.ndarray:
    """The carrot moved towards the goal over ground by at most speed_m_s · dt_s (depth goes at once)."""
    step_n, step_e = goal_ned_m[0] - carrot_ned_m[0], goal_ned_m[1] - carrot_ned_m[1]
    distance = math.hypot(step_n, step_e)
    reach = speed_m_s * dt_s
    if distance <= reach:
        return np.array(goal_ned_m, float)
    k = reach / distance
    return np.array([carrot_ned_m[0] + k * step_n, carrot_ned_m[1] + k * step_e, goal_ned_m[2]])


def steered(target, sticks: np.ndarray, speed_m_s: float, depth_rate_m_s: float, dt_s: float):
    """The held pose `target` (autopilot.core.Target) moved by the pilot's sticks (x forward, y right, z down,
    r yaw right, each -1..1) over dt_s."""
    x, y, z, r = sticks.tolist()
    yaw = target.yaw_rad
    c, s = math.cos(yaw), math.sin(yaw)
    step = np.array([speed_m_s * (c * x - s * y), speed_m_s * (s * x + c * y), depth_rate_m_s * z]) * dt_s
    new_yaw = math.remainder(yaw + PILOT_YAW_RATE_RAD_S * r * dt_s, 2 * math.pi)
    return type(target)(target.pos_ned_m + step, new_yaw)


@dataclass(frozen=True)
class Circle:
    """A horizontal circle: centre (3,) world NED [m], radius [m], angular rate [rad/s] (positive clockwise
    seen from above, ArduSub's default direction)."""

    center_ned_m: np.ndarray
    radius_m: float
    rate_rad_s: float

    @staticmethod
    def ahead_of(x12: np.ndarray, radius_m: float, rate_rad_s: float) -> tuple["Circle", float]:
        """The circle whose centre is radius_m ahead of the vehicle (x12), and the vehicle's angle on it."""
        yaw = float(x12[YAW])
        ahead = radius_m * math.cos(yaw), radius_m * math.sin(yaw)
        center = np.array([x12[NORTH] + ahead[0], x12[EAST] + ahead[1], x12[DOWN]])
        return Circle(center, radius_m, rate_rad_s), yaw + math.pi

    def point(self, angle_rad: float) -> tuple[np.ndarray, float]:
        """Position on the circle at angle_rad from the centre, and the heading that faces the centre."""
        c, s = math.cos(angle_rad), math.sin(angle_rad)
        pos = self.center_ned_m + np.array([self.radius_m * c, self.radius_m * s, 0.0])
        return pos, math.atan2(-s, -c)
