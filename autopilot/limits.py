"""The limits a vehicle keeps, whoever asks: depth between the surface and a maximum, a horizontal fence round
home, the fence's polygons and circles (`autopilot.zones`, uploaded as the fence list), a largest jump per
setpoint, a largest commanded speed. Pure functions of numbers (world NED, SI).

ArduSub's names and meanings (AC_Fence, ArduSub Parameters.cpp) where they exist: FENCE_ENABLE, FENCE_ALT_MIN
(the deepest the vehicle may go, as a negative altitude: -300 m is 300 m deep), FENCE_RADIUS (m from home),
FENCE_ACTION, SURFACE_DEPTH (cm, negative: the depth reading at the surface; the vehicle never targets above
it), SURFACE_MAX_THR (the share of the upward thrust left at SURFACE_DEPTH in the depth-holding modes,
`ModeAlthold::control_depth`), WPNAV_SPEED (cm/s). SETPT_MAX_DIST_M has no ArduSub counterpart. Deliberate
differences: the fence is on by default with ArduPilot's 300 m radius and a 300 m depth (ArduSub: off, 10 m),
so that a fresh vehicle refuses 1e30 m; FENCE_ACTION's values are Tidehold's (below), not ArduPilot's
flight-mode actions; SURFACE_DEPTH defaults to the preset's surface (the depth of CO with the hull's top at
the water line) rather than ArduSub's -10 cm.
"""

import math
from dataclasses import dataclass

import numpy as np

from autopilot.zones import Zone

__all__ = ["FENCE_ACTIONS", "Limits"]

FLOAT32_MAX = 3.4e38
# FENCE_ACTION: what a breach while armed does
REPORT, HOLD, SURFACE, DISARM = 0, 1, 2, 3
FENCE_ACTIONS = {REPORT: "report only", HOLD: "hold at the fence", SURFACE: "surface", DISARM: "disarm"}
SURFACE_APPROACH_M = 1.0  # SURFACE_MAX_THR's limit starts this far below SURFACE_DEPTH (ArduSub's 1 m)
ZONE_MARGIN_M = 0.5  # a point moved inside a zone goes this far past its boundary
INSIDE_PASSES = 16  # pushes into one zone after another before the nearest single push is taken


@dataclass(frozen=True)
class Limits:
    """The vehicle's limits; `enabled` False leaves only the float32 range (what MAVLink can carry).

    max_depth_m : deepest target [m, NED z]; surface_depth_m : shallowest target [m] (ArduSub SURFACE_DEPTH);
    fence_radius_m : horizontal distance from home [m]; max_setpoint_m : largest distance of a new target
    from the vehicle [m] (0: none); max_speed_m_s : velocity setpoints are clamped to this;
    action : FENCE_ACTION; zones : the fence's inclusion and exclusion zones (world NED);
    surface_max_throttle : the share of the full upward thrust left at the surface (SURFACE_MAX_THR)
    """

    enabled: bool = True
    max_depth_m: float = 300.0
    surface_depth_m: float = 0.0
    fence_radius_m: float = 300.0
    max_setpoint_m: float = 500.0
    max_speed_m_s: float = 1.0
    action: int = HOLD
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    zones: tuple[Zone, ...] = ()
    surface_max_throttle: float = 0.1

    def position_refusal(self, pos_ned_m: np.ndarray) -> str | None:
        """Why a target at `pos_ned_m` is refused (naming the limit), or None."""
        pos = np.asarray(pos_ned_m, float)
        if not np.all(np.abs(pos) < FLOAT32_MAX):
            return "beyond float32"
        if not self.enabled:
            return None
        if pos[2] > self.max_depth_m:
            return f"deeper than FENCE_ALT_MIN {-self.max_depth_m:g} m"
        if pos[2] < self.surface_depth_m:
            return f"above SURFACE_DEPTH {-self.surface_depth_m * 100:g} cm"
        if self.horizontal_m(pos) > self.fence_radius_m:
            return f"outside FENCE_RADIUS {self.fence_radius_m:g} m"
        zone = self.zone_violated(float(pos[0]), float(pos[1]))
        if zone is not None:
            return f"{'outside' if zone.inclusion else 'inside'} {zone.name}"
        return None

    def setpoint_refusal(self, pos_ned_m: np.ndarray, vehicle_ned_m: np.ndarray) -> str | None:
        """`position_refusal`, and `jump_refusal`."""
        return self.position_refusal(pos_ned_m) or self.jump_refusal(pos_ned_m, vehicle_ned_m)

    def jump_refusal(self, pos_ned_m: np.ndarray, vehicle_ned_m: np.ndarray) -> str | None:
        """A target farther from the vehicle than SETPT_MAX_DIST_M (none while the vehicle's position is not
        finite). In floats: a velocity target is checked every control step."""
        if not self.enabled or not self.max_setpoint_m:
            return None
        here, there = [float(v) for v in vehicle_ned_m], [float(v) for v in pos_ned_m]
        if all(map(math.isfinite, here)) and math.dist(there, here) > self.max_setpoint_m:
            return f"farther than SETPT_MAX_DIST_M {self.max_setpoint_m:g} m"
        return None

    def horizontal_m(self, pos_ned_m: np.ndarray) -> float:
        return math.hypot(pos_ned_m[0] - self.home_ned_m[0], pos_ned_m[1] - self.home_ned_m[1])

    def zone_violated(self, n: float, e: float) -> Zone | None:
        """The first zone the point (n, e) is not allowed in, or None."""
        return next((z for z in self.zones if z.violated_by(n, e)), None)

    def inside(self, pos_ned_m: np.ndarray) -> np.ndarray:
        """A point of the allowed volume near `pos_ned_m` (itself when inside): the nearest one for the depth
        and FENCE_RADIUS; across a zone's boundary, ZONE_MARGIN_M in, for the zones."""
        pos = np.clip(np.asarray(pos_ned_m, float), -FLOAT32_MAX / 2, FLOAT32_MAX / 2)
        if not self.enabled:
            return pos
        out = pos.copy()
        out[2] = min(max(out[2], self.surface_depth_m), self.max_depth_m)
        out[:2] = self._within_radius(*out[:2])
        if self.zones:
            out[:2] = self._within_zones(float(out[0]), float(out[1]))
        return out

    def _within_radius(self, n: float, e: float) -> tuple[float, float]:
        hn, he = self.home_ned_m[:2]
        r = math.hypot(n - hn, e - he)
        if r <= self.fence_radius_m:
            return n, e
        return hn + (n - hn) * (self.fence_radius_m / r), he + (e - he) * (self.fence_radius_m / r)

    def _allowed(self, n: float, e: float) -> bool:
        hn, he = self.home_ned_m[:2]
        return math.hypot(n - hn, e - he) <= self.fence_radius_m and self.zone_violated(n, e) is None

    def _within_zones(self, n: float, e: float) -> tuple[float, float]:
        """Pushed into each zone it breaks in turn (and back within FENCE_RADIUS); where that does not settle
        (zones that overlap awkwardly), the nearest allowed point among one push into each zone and points
        along every zone's boundary; else as is (no point is allowed)."""
        p = (n, e)
        for _ in range(INSIDE_PASSES):
            zone = self.zone_violated(*p)
            if zone is None:
                return p
            p = self._within_radius(*zone.pushed_in(*p, ZONE_MARGIN_M))
        candidates = [z.pushed_in(n, e, ZONE_MARGIN_M) for z in self.zones]
        candidates += [q for z in self.zones for q in z.boundary_points(ZONE_MARGIN_M)]
        allowed = [q for q in (self._within_radius(*c) for c in candidates) if self._allowed(*q)]
        return min(allowed, key=lambda q: math.hypot(q[0] - n, q[1] - e)) if allowed else p

    def breach(self, pos_ned_m: np.ndarray) -> str | None:
        """Which limit the vehicle at `pos_ned_m` is outside (None: inside, not finite, or limits off).
        In floats: it runs every control step."""
        if not self.enabled:
            return None
        x, y, z = np.asarray(pos_ned_m, float).tolist()
        if z > self.max_depth_m:  # nan compares False: a non-finite state is not a breach
            return "max depth"
        if math.hypot(x - self.home_ned_m[0], y - self.home_ned_m[1]) > self.fence_radius_m:
            return "fence radius"
        zone = self.zone_violated(x, y) if self.zones and math.isfinite(x + y) else None
        return None if zone is None else zone.name

    def clamp_velocity(self, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """A velocity setpoint no faster than max_speed_m_s, same direction."""
        vel = np.asarray(vel_ned_m_s, float)
        scale = float(np.max(np.abs(vel)))  # the norm of 3e38 overflows; of vel / scale it does not
        speed = scale * float(np.linalg.norm(vel / scale)) if scale > 0 else 0.0
        return vel * (self.max_speed_m_s / speed) if speed > self.max_speed_m_s else vel

    def upward_thrust_share(self, depth_m: float) -> float:
        """The share of the full upward thrust allowed at depth_m [m] (ArduSub `ModeAlthold::control_depth`):
        all of it from SURFACE_APPROACH_M below SURFACE_DEPTH, falling linearly to SURFACE_MAX_THR there and
        above, so that near the surface the depth controller cannot drive the hull out of the water."""
        below = min(max(depth_m - self.surface_depth_m, 0.0), SURFACE_APPROACH_M) / SURFACE_APPROACH_M
        return self.surface_max_throttle + (1.0 - self.surface_max_throttle) * below

    def depth_inside(self, depth_m: float) -> float:
        """A target depth kept between the surface and the maximum depth."""
        return min(max(depth_m, self.surface_depth_m), self.max_depth_m) if self.enabled else depth_m
