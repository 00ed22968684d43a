"""The limits the core keeps (autopilot/limits.py), in process: targets and missions outside them refused
with the limit named and nothing changed, velocity setpoints clamped, a fence breach running FENCE_ACTION
once, a controller fault latching the failsafe; and, for any target (hypothesis), either exactly that target
within the limits or no change and a refusal."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core import CRITICAL, WARNING, AutopilotCore, Target, Waypoint
from autopilot.limits import DISARM, HOLD, REPORT, SURFACE, Limits
from autopilot.params import Params, apply_params, definitions
from sim.model.vehicle import load_vehicle
from sim.plant import PlantState
from sim.wire.names import Mode

BLUEROV = load_vehicle("bluerov2-heavy")
START = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)


def armed_core(pose=START, **limits) -> AutopilotCore:
    core = AutopilotCore(BLUEROV, "lqr")
    core.limits = dataclasses.replace(core.limits, **limits)
    core.control_step(0, PlantState.from_eta(np.array(pose, float), np.zeros(6)).x12)
    assert core.set_mode(Mode.GUIDED).ok and core.arm().ok
    return core


def snapshot(core: AutopilotCore) -> tuple:
    return (core.armed, core.mode, core.target.pos_ned_m.tolist(), core.target.yaw_rad, len(core.mission))


@pytest.mark.parametrize(
    ("pos", "limit"),
    [
        ((1e30, 0.0, 10.0), "FENCE_RADIUS"),
        ((0.0, 0.0, -5.0), "SURFACE_DEPTH"),
        ((0.0, 0.0, 10_000.0), "FENCE_ALT_MIN"),
        ((3.4e38, 0.0, 10.0), "float32"),
    ],
)
def test_a_target_outside_the_limits_is_refused_naming_the_limit(pos, limit):
    core = armed_core()
    before = snapshot(core)
    result = core.set_target(Target(np.array(pos), 0.0))
    assert not result.ok and limit in result.reason and core.events[-1] == (WARNING, result.reason)
    assert snapshot(core) == before


def test_a_setpoint_farther_than_the_largest_jump_is_refused():
    core = armed_core(max_setpoint_m=20.0)
    assert not core.set_target(Target(np.array([0.0, 25.0, 10.0]), 0.0)).ok
    assert "SETPT_MAX_DIST_M" in core.events[-1][1]
    assert core.set_target(Target(np.array([0.0, 15.0, 10.0]), 0.0)).ok


def test_a_mission_with_one_item_outside_is_refused_whole():
    core = armed_core()
    far = [Waypoint(np.array([5.0, 0.0, 10.0]), 0.0), Waypoint(np.array([1e6, 0.0, 10.0]), 0.0)]
    result = core.set_mission(far)
    assert not result.ok and result.reason.startswith("Mission #1") and "FENCE_RADIUS" in result.reason
    assert core.mission == []


def test_velocity_is_clamped_to_the_max_speed_even_at_float32_extremes():
    limits = Limits(max_speed_m_s=0.5)
    np.testing.assert_allclose(limits.clamp_velocity(np.array([3e38, 0.0, 0.0])), [0.5, 0.0, 0.0])
    np.testing.assert_allclose(limits.clamp_velocity(np.array([0.1, 0.2, 0.0])), [0.1, 0.2, 0.0])
    np.testing.assert_allclose(np.linalg.norm(limits.clamp_velocity(np.array([3e38, -3e38, 1e38]))), 0.5)


@pytest.mark.parametrize(("action", "mode", "armed"), [(HOLD, Mode.POSITION_HOLD, True),
                                                       (SURFACE, Mode.POSITION_HOLD, True),
                                                       (DISARM, Mode.GUIDED, False),
                                                       (REPORT, Mode.GUIDED, True)])
def test_a_fence_breach_runs_the_fence_action_once_and_reports_it(action, mode, armed):
    core = armed_core(fence_radius_m=5.0, action=action)
    outside = PlantState.from_eta(np.array([6.0, 0.0, 10.0, 0, 0, 0]), np.zeros(6)).x12
    for k in (1, 2, 3):
        core.control_step(k * 20_000, outside)
    breaches = [e for e in core.events if e[0] == CRITICAL]
    assert len(breaches) == 1 and breaches[0][1].startswith("Fence breach: fence radius")
    assert core.mode is mode and core.armed is armed
    if action in (HOLD, SURFACE):
        np.testing.assert_allclose(core.target.pos_ned_m[:2], [5.0, 0.0])  # held at the boundary
        assert core.target.pos_ned_m[2] == (10.0 if action == HOLD else core.limits.surface_depth_m)


def test_a_controller_that_raises_zeroes_thrust_and_latches_the_failsafe_until_disarmed():
    core = armed_core()
    here = core.x12.copy()
    assert core.set_target(Target(np.array([1.0, 0.0, 10.0]), 0.0)).ok
    assert core.control_step(20_000, here).any()

    def broken(*args):
        raise FloatingPointError("diverged")

    core._control.step = broken  # the fault an unstable tuning or a bug would raise
    assert not core.control_step(40_000, here).any()
    assert core.failsafe == "controller fault"
    assert core.events[-1] == (CRITICAL, "Failsafe: controller raised FloatingPointError")
    assert not core.control_step(60_000, here).any()  # latched
    core.disarm()
    assert core.failsafe is None and core.arm().ok


def test_the_limit_parameters_reach_the_core_and_an_inconsistent_pair_is_refused():
    core = armed_core()
    params = Params(definitions(core.settings, core.controller_name))
    assert params.set("FENCE_RADIUS", 50.0) == "" and apply_params(params, core, ["FENCE_RADIUS"]) == ""
    assert core.limits.fence_radius_m == 50.0
    assert params.set("FENCE_ALT_MIN", -20.0) == "" and apply_params(params, core, ["FENCE_ALT_MIN"]) == ""
    assert core.limits.max_depth_m == 20.0
    assert params.set("FENCE_ENABLE", 0) == "" and apply_params(params, core, ["FENCE_ENABLE"]) == ""
    assert core.set_target(Target(np.array([1e6, 0.0, 10.0]), 0.0)).ok  # off: only float32 remains
    assert not core.set_target(Target(np.array([3.4e38, 0.0, 10.0]), 0.0)).ok


finite = st.floats(min_value=-1e40, max_value=1e40, allow_nan=False, allow_infinity=False)
anything = st.one_of(finite, st.just(float("nan")), st.just(float("inf")))


@settings(max_examples=300, deadline=None)
@given(n=anything, e=anything, d=anything, yaw=anything)
def test_any_target_is_taken_exactly_within_the_limits_or_refused_with_nothing_changed(n, e, d, yaw):
    core = CORE
    core.target = Target(np.array([1.0, 2.0, 10.0]), 0.0)
    before = snapshot(core)
    events = len(core.events)
    result = core.set_target(Target(np.array([n, e, d]), yaw))
    if result.ok:
        assert core.target.pos_ned_m.tolist() == [n, e, d] and core.target.yaw_rad == yaw
        assert core.limits.setpoint_refusal(core.target.pos_ned_m, core.x12[:3]) is None
    else:
        assert snapshot(core) == before and core.events[-1] == (WARNING, result.reason)
        assert len(core.events) == min(events + 1, core.events.maxlen)


CORE = armed_core()


waypoint = st.builds(
    Waypoint,
    st.tuples(anything, anything, anything).map(np.array),
    anything,
    st.one_of(finite, anything),
    st.one_of(finite, anything),
)


@settings(max_examples=200, deadline=None)
@given(waypoints=st.lists(waypoint, max_size=4))
def test_any_mission_is_stored_as_given_within_the_limits_or_refused_with_the_old_one_kept(waypoints):
    core = CORE
    assert core.set_mission([Waypoint(np.array([1.0, 1.0, 10.0]), 0.0)]).ok
    result = core.set_mission(waypoints)
    if result.ok:
        assert len(core.mission) == len(waypoints)
        for stored, asked in zip(core.mission, waypoints, strict=True):
            assert stored.pos_ned_m.tolist() == asked.pos_ned_m.tolist()
            assert core.limits.position_refusal(stored.pos_ned_m) is None
    else:
        assert [w.pos_ned_m.tolist() for w in core.mission] == [[1.0, 1.0, 10.0]]
        assert core.events[-1] == (WARNING, result.reason)


PARAMS = Params(definitions(CORE.settings, CORE.controller_name))


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from([d.name for d in PARAMS.defs] + ["NOT_A_PARAM", ""]), value=anything)
def test_any_parameter_value_is_stored_exactly_within_its_bounds_or_refused_unchanged(name, value):
    before = PARAMS.value(name) if name in PARAMS else None
    reason = PARAMS.set(name, value)
    if not reason:
        d = PARAMS.defs[PARAMS.index(name)]
        assert PARAMS.value(name) == value and d.min <= value <= d.max and (not d.values or value in d.values)
        PARAMS.set(name, before)
    else:
        assert name not in PARAMS or PARAMS.value(name) == before
