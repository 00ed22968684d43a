"""The fence's polygons and circles in the limits (autopilot/zones.py, autopilot/limits.py), in process:
targets and missions outside an inclusion zone or inside an exclusion zone refused naming the zone, a breach
running FENCE_ACTION with the held target inside, the point inside found across awkward zones, the zones kept
when a limit parameter changes; and (hypothesis) the even-odd containment of star-shaped polygons against a
winding number, and `inside` giving an allowed point, the point itself when it is allowed."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from autopilot.core import CRITICAL, AutopilotCore, Target, Waypoint
from autopilot.limits import HOLD, ZONE_MARGIN_M, Limits
from autopilot.params import Params, apply_params, definitions
from autopilot.zones import CircleZone, PolygonZone
from sim.model.vehicle import load_vehicle
from sim.plant import PlantState
from sim.wire.names import Mode

SQUARE = PolygonZone(True, ((0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)), "polygon #0")
U_SHAPE = PolygonZone(  # a U open to the north: the notch 40..60 east, north of 30 m, is outside
    True,
    ((0.0, 0.0), (100.0, 0.0), (100.0, 40.0), (30.0, 40.0), (30.0, 60.0), (100.0, 60.0), (100.0, 100.0),
     (0.0, 100.0)),
    "polygon #0",
)
ROCK = CircleZone(False, (50.0, 50.0), 10.0, "circle #4")


def limits(*zones) -> Limits:
    return Limits(zones=zones)


@pytest.mark.parametrize(
    ("zones", "pos", "refusal"),
    [
        ((SQUARE,), (50.0, 50.0, 10.0), None),
        ((SQUARE,), (150.0, 50.0, 10.0), "outside polygon #0"),
        ((SQUARE,), (50.0, -0.1, 10.0), "outside polygon #0"),
        ((SQUARE, ROCK), (50.0, 55.0, 10.0), "inside circle #4"),
        ((SQUARE, ROCK), (50.0, 61.0, 10.0), None),
        ((U_SHAPE,), (80.0, 50.0, 10.0), "outside polygon #0"),  # in the notch
        ((U_SHAPE,), (20.0, 50.0, 10.0), None),  # below it
        ((U_SHAPE,), (80.0, 20.0, 10.0), None),  # in an arm
    ],
)
def test_a_position_outside_an_inclusion_or_inside_an_exclusion_zone_is_refused_naming_it(
    zones, pos, refusal
):
    assert limits(*zones).position_refusal(np.array(pos)) == refusal
    assert limits(*zones).breach(np.array(pos)) == (None if refusal is None else refusal.split(" ", 1)[1])


def test_the_depth_and_radius_come_first_and_a_non_finite_state_is_no_breach():
    lim = limits(SQUARE)
    assert "FENCE_ALT_MIN" in lim.position_refusal(np.array([50.0, 50.0, 1e4]))
    assert "FENCE_RADIUS" in lim.position_refusal(np.array([500.0, 50.0, 10.0]))
    assert lim.breach(np.array([math.nan, 50.0, 10.0])) is None
    assert dataclasses.replace(lim, enabled=False).position_refusal(np.array([150.0, 50.0, 10.0])) is None


@pytest.mark.parametrize(
    ("zones", "pos", "expected_ne"),
    [
        ((SQUARE,), (150.0, 50.0, 10.0), (100.0 - ZONE_MARGIN_M, 50.0)),  # across the nearest edge
        ((SQUARE,), (-10.0, -10.0, 10.0), (ZONE_MARGIN_M / math.sqrt(2),) * 2),  # past the corner
        ((SQUARE, ROCK), (50.0, 53.0, 10.0), (50.0, 60.0 + ZONE_MARGIN_M)),  # out of the rock
        ((U_SHAPE,), (80.0, 45.0, 10.0), (80.0, 40.0 - ZONE_MARGIN_M)),  # out of the notch, nearest side
        ((SQUARE,), (50.0, 50.0, 10.0), (50.0, 50.0)),  # inside: itself
    ],
)
def test_inside_is_the_nearest_boundary_point_moved_in(zones, pos, expected_ne):
    lim = limits(*zones)
    out = lim.inside(np.array(pos))
    np.testing.assert_allclose(out[:2], expected_ne, atol=1e-9)
    assert out[2] == pos[2] and lim.position_refusal(out) is None


def test_inside_settles_where_zones_overlap_awkwardly():
    # a rock over the square's edge: out of the rock is out of the square, back in is into the rock
    rock = CircleZone(False, (100.0, 50.0), 10.0, "circle #4")
    lim = limits(SQUARE, rock)
    for pos in ([100.0, 50.0, 10.0], [105.0, 52.0, 10.0], [95.0, 50.0, 10.0], [120.0, 50.0, 10.0]):
        out = lim.inside(np.array(pos))
        assert lim.position_refusal(out) is None, (pos, out)
    np.testing.assert_allclose(lim.inside(np.array([95.0, 50.0, 10.0]))[:2], [90.0 - ZONE_MARGIN_M, 50.0])


def test_inside_keeps_within_the_radius_fence_too():
    far = PolygonZone(True, ((0.0, 0.0), (1000.0, 0.0), (1000.0, 10.0), (0.0, 10.0)), "polygon #0")
    lim = Limits(fence_radius_m=300.0, zones=(far,))
    out = lim.inside(np.array([500.0, 50.0, 10.0]))
    assert lim.position_refusal(out) is None and math.hypot(*out[:2]) <= 300.0


def armed_core(zones, action=HOLD) -> AutopilotCore:
    core = AutopilotCore(load_vehicle("bluerov2-heavy"), "lqr")
    core.limits = dataclasses.replace(core.limits, zones=zones, action=action)
    core.control_step(0, PlantState.from_eta(np.array([50.0, 50.0, 10.0, 0, 0, 0]), np.zeros(6)).x12)
    assert core.set_mode(Mode.GUIDED).ok and core.arm().ok
    return core


def test_the_core_refuses_targets_and_missions_in_a_zone_and_holds_inside_on_a_breach():
    core = armed_core((SQUARE, ROCK))
    assert not core.set_target(Target(np.array([50.0, 55.0, 10.0]), 0.0)).ok
    assert "inside circle #4" in core.events[-1][1]
    mission = [Waypoint(np.array([20.0, 20.0, 10.0]), 0.0), Waypoint(np.array([120.0, 20.0, 10.0]), 0.0)]
    result = core.set_mission(mission)
    assert not result.ok and "outside polygon #0" in result.reason and core.mission == []

    outside = PlantState.from_eta(np.array([103.0, 20.0, 10.0, 0, 0, 0]), np.zeros(6)).x12
    for k in (1, 2, 3):
        core.control_step(k * 20_000, outside)
    breaches = [text for severity, text in core.events if severity == CRITICAL]
    assert breaches == ["Fence breach: polygon #0, hold at the fence"]
    assert core.mode is Mode.POSITION_HOLD
    np.testing.assert_allclose(core.target.pos_ned_m, [100.0 - ZONE_MARGIN_M, 20.0, 10.0])


def test_a_limit_parameter_change_keeps_the_zones():
    core = armed_core((SQUARE,))
    params = Params(definitions(core.settings, core.controller_name))
    assert params.set("FENCE_RADIUS", 200.0) == "" and apply_params(params, core, ["FENCE_RADIUS"]) == ""
    assert core.limits.fence_radius_m == 200.0 and core.limits.zones == (SQUARE,)


def star(center, radii) -> PolygonZone:
    """A star-shaped polygon round `center` (always simple): vertex k at angle 2πk/n, radius radii[k]."""
    n = len(radii)
    vertices = tuple(
        (center[0] + r * math.cos(2 * math.pi * k / n), center[1] + r * math.sin(2 * math.pi * k / n))
        for k, r in enumerate(radii)
    )
    return PolygonZone(True, vertices, "polygon #0")


def winding_number(zone: PolygonZone, n: float, e: float) -> int:
    total = 0.0
    vs = zone.vertices_ne_m
    for (n0, e0), (n1, e1) in zip(vs, vs[1:] + vs[:1], strict=True):
        total += math.remainder(math.atan2(e1 - e, n1 - n) - math.atan2(e0 - e, n0 - n), 2 * math.pi)
    return round(total / (2 * math.pi))


def boundary_distance(zone: PolygonZone, n: float, e: float) -> float:
    vs = zone.vertices_ne_m
    edges = zip(vs, vs[1:] + vs[:1], strict=True)
    return min(math.hypot(*np.subtract((n, e), _nearest(n, e, a, b))) for a, b in edges)


def _nearest(n, e, a, b):
    d = np.subtract(b, a)
    t = min(max(np.dot(np.subtract((n, e), a), d) / max(np.dot(d, d), 1e-300), 0.0), 1.0)
    return np.add(a, t * d)


stars = st.builds(
    star,
    st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    st.lists(st.floats(5.0, 100.0), min_size=3, max_size=12),
)
points = st.tuples(st.floats(-200, 200), st.floats(-200, 200))


@settings(max_examples=300, deadline=None)
@given(stars, points)
def test_polygon_containment_is_the_winding_number_of_a_simple_polygon(zone, point):
    assume(boundary_distance(zone, *point) > 1e-6)
    assert zone.contains(*point) == (winding_number(zone, *point) != 0)


@settings(max_examples=300, deadline=None)
@given(stars, points, st.floats(0.0, 300.0))
def test_inside_gives_an_allowed_point_and_an_allowed_point_itself(zone, point, depth_m):
    lim = limits(zone)
    pos = np.array([*point, depth_m])
    out = lim.inside(pos)
    assert lim.position_refusal(out) is None
    if lim.position_refusal(pos) is None:
        np.testing.assert_array_equal(out, pos)
