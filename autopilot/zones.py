"""Fence zones: polygons and circles the vehicle must stay inside (inclusion) or outside (exclusion), as
ArduPilot's AC_PolyFence keeps them. Pure geometry on the horizontal plane (world NED north, east [m]).

A point is in a polygon by the even-odd rule (the polygon need not be convex; its edges should not cross).
Every inclusion zone must hold the vehicle (their intersection, ArduPilot's default; FENCE_OPTIONS' union is
not offered), and no exclusion zone may.
"""

import math
from dataclasses import dataclass

__all__ = ["CircleZone", "PolygonZone", "Zone"]

Point = tuple[float, float]
SAMPLES = 8  # boundary points per polygon edge (4 × this round a circle)
MARGIN_HALVINGS = 20  # a push into a polygon tries its margin, then half of it, and so on this many times


@dataclass(frozen=True)
class PolygonZone:
    """vertices_ne_m : (north, east) [m] of each vertex, in order, 3 or more; name : how refusals say it."""

    inclusion: bool
    vertices_ne_m: tuple[Point, ...]
    name: str

    def contains(self, n: float, e: float) -> bool:
        inside = False
        vs = self.vertices_ne_m
        n0, e0 = vs[-1]
        for n1, e1 in vs:
            if (e1 > e) != (e0 > e) and n < n0 + (n1 - n0) * (e - e0) / (e1 - e0):
                inside = not inside
            n0, e0 = n1, e1
        return inside

    def violated_by(self, n: float, e: float) -> bool:
        return self.contains(n, e) != self.inclusion

    def pushed_in(self, n: float, e: float, margin_m: float) -> Point:
        """The point of the boundary nearest (n, e), moved margin_m (less in a narrow corner) to the side the
        vehicle may be on."""
        vs = self.vertices_ne_m
        best, k, q = math.inf, 0, vs[0]  # distance, nearest edge (from vertex k - 1 to k), nearest point
        for j in range(len(vs)):
            qj = _nearest_on_segment(n, e, *vs[j - 1], *vs[j])
            d = math.hypot(qj[0] - n, qj[1] - e)
            if d < best:
                best, k, q = d, j, qj
        directions = []
        if best > 1e-9:  # across the boundary from (n, e): inwards at a convex corner too
            directions.append(((q[0] - n) / best, (q[1] - e) / best))
        (n0, e0), (n1, e1) = vs[k - 1], vs[k]
        directions += _both_ways(_unit(e0 - e1, n1 - n0))  # the edge's normal
        for v in (k - 1, k):
            if math.dist(q, vs[v]) < 1e-6:  # on a corner: along its bisector
                a, b = vs[v - 1], vs[(v + 1) % len(vs)]
                ua, ub = _unit(a[0] - q[0], a[1] - q[1]), _unit(b[0] - q[0], b[1] - q[1])
                directions += _both_ways(_unit(ua[0] + ub[0], ua[1] + ub[1]))
        for halvings in range(MARGIN_HALVINGS):  # a narrow corner has no room for the whole margin
            m = margin_m / 2**halvings
            for dn, de in directions:
                p = (q[0] + m * dn, q[1] + m * de)
                if not self.violated_by(*p):
                    return p
        return q

    def boundary_points(self, margin_m: float) -> list[Point]:
        """Points along every edge, pushed margin_m in: where to look when single pushes do not settle."""
        vs = self.vertices_ne_m
        along = [
            (n0 + (n1 - n0) * k / SAMPLES, e0 + (e1 - e0) * k / SAMPLES)
            for (n0, e0), (n1, e1) in zip(vs[-1:] + vs[:-1], vs, strict=True)
            for k in range(SAMPLES)
        ]
        return [self.pushed_in(n, e, margin_m) for n, e in along]


@dataclass(frozen=True)
class CircleZone:
    """center_ne_m : (north, east) [m]; radius_m > 0; name : how refusals say it."""

    inclusion: bool
    center_ne_m: Point
    radius_m: float
    name: str

    def contains(self, n: float, e: float) -> bool:
        return math.hypot(n - self.center_ne_m[0], e - self.center_ne_m[1]) < self.radius_m

    def violated_by(self, n: float, e: float) -> bool:
        # inclusion: on the circle is inside (as FENCE_RADIUS); exclusion: on it is outside
        r = math.hypot(n - self.center_ne_m[0], e - self.center_ne_m[1])
        return r > self.radius_m if self.inclusion else r < self.radius_m

    def pushed_in(self, n: float, e: float, margin_m: float) -> Point:
        cn, ce = self.center_ne_m
        r = math.hypot(n - cn, e - ce)
        un, ue = ((n - cn) / r, (e - ce) / r) if r > 0 else (1.0, 0.0)
        to = max(self.radius_m - margin_m, 0.0) if self.inclusion else self.radius_m + margin_m
        return cn + un * to, ce + ue * to

    def boundary_points(self, margin_m: float) -> list[Point]:
        """Points round the circle, margin_m in: where to look when single pushes do not settle."""
        cn, ce = self.center_ne_m
        to = max(self.radius_m - margin_m, 0.0) if self.inclusion else self.radius_m + margin_m
        angles = (2 * math.pi * k / (4 * SAMPLES) for k in range(4 * SAMPLES))
        return [(cn + to * math.cos(a), ce + to * math.sin(a)) for a in angles]


Zone = PolygonZone | CircleZone


def _unit(n: float, e: float) -> Point:
    length = math.hypot(n, e)
    return (n / length, e / length) if length > 0 else (1.0, 0.0)


def _both_ways(u: Point) -> list[Point]:
    return [u, (-u[0], -u[1])]


def _nearest_on_segment(n: float, e: float, n0: float, e0: float, n1: float, e1: float) -> Point:
    dn, de = n1 - n0, e1 - e0
    length2 = dn * dn + de * de
    t = 0.0 if length2 == 0 else min(max(((n - n0) * dn + (e - e0) * de) / length2, 0.0), 1.0)
    return n0 + t * dn, e0 + t * de
