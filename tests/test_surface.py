"""The water's surface: the plant's hull loses buoyancy as it emerges and its thrusters push nothing in air;
the autopilot takes the surface from the preset (SURFACE_DEPTH's default, SURFACE mode, RTL) and limits the
upward thrust near it in the depth-holding modes (ArduSub's SURFACE_MAX_THR).

In process: sim.plant.Plant (both integrators) and autopilot.core.AutopilotCore, bluerov2-heavy at 50 Hz.
"""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control.allocation import pilot_wrench_scale
from autopilot.core import AutopilotCore, Target
from autopilot.params import params_for_core
from sim.model.vehicle import load_vehicle
from sim.plant import Plant, PlantState
from sim.scenario import hover_scenario
from sim.wire.names import Mode

BLUEROV = load_vehicle("bluerov2-heavy")
PAPER_AUV = load_vehicle("paper-auv")
DT_S = 1.0 / BLUEROV.control_rate_hz
FULL_UP_N = np.array([0.0] * 4 + [BLUEROV.thrusters.min_thrust_n[4]] * 4)  # the verticals' most upward thrust


def at(depth_m: float, w_m_s: float = 0.0) -> PlantState:
    """At rest (or sinking at w_m_s), level, CO at depth_m."""
    return PlantState.from_eta(np.array([0, 0, depth_m, 0, 0, 0.0]), np.array([0, 0, w_m_s, 0, 0, 0.0]))


def depths(plant: Plant, command_n: np.ndarray, seconds: float) -> np.ndarray:
    """CO's depth after each step of `seconds` with `command_n` held [m]."""
    return np.array([plant.step(command_n, DT_S).pos_ned_m[2] for _ in range(round(seconds / DT_S))])


def test_a_positively_buoyant_vehicle_floats_at_its_waterline():
    """Disarmed, 7.4 N lighter than the water it displaces, from 2 m deep: it rises and settles level and at
    rest with the submerged fraction W / B of its hull, CO at h (W/B - ½) = 11.35 cm."""
    vehicle = dataclasses.replace(BLUEROV, buoyancy_n=140.0)
    plant = Plant(vehicle, at(2.0))
    z = depths(plant, np.zeros(8), 60.0)
    waterline_m = vehicle.hull_height_m * (vehicle.weight_n / vehicle.buoyancy_n - 0.5)
    assert waterline_m == pytest.approx(0.1135, abs=1e-4)
    assert z[-1] == pytest.approx(waterline_m, abs=1e-6)
    assert z.min() > waterline_m - 0.05  # it overshoots the waterline by a few cm, no more
    np.testing.assert_allclose(plant.state.x12[3:], 0.0, atol=1e-6)


def test_full_upward_thrust_cannot_lift_the_hull_out_of_the_water():
    """The verticals give 160 N upwards against 0.98 N of excess weight: without the surface it would fly
    away. The hull rises until the verticals (level with CO) break the surface and stop pushing; it stays
    there, CO within a few cm of the water line, never more than its half height out."""
    plant = Plant(BLUEROV, at(2.0))
    z = depths(plant, FULL_UP_N, 20.0)
    assert z.min() > -BLUEROV.surface_depth_m + 0.05
    assert np.abs(z[-250:]).max() < 0.03  # the last 5 s: at the surface, the verticals in and out of it


@pytest.mark.parametrize("integrator", ["nonlinear", "paper"])
def test_under_water_the_surface_changes_no_bit(integrator):
    """A hover run 10 m deep, and a 5 s climb from 3 m that stops short of the surface, are bit-identical for
    a hull of any height that stays under water (a flatter hull reaches the surface later)."""
    flat = dataclasses.replace(BLUEROV, hull_height_m=1e-6)
    scenario = hover_scenario("bluerov2-heavy", "hover", duration_s=5.0)
    for start, command_n in ((scenario.initial, FULL_UP_N / 4), (at(3.0), FULL_UP_N / 8)):
        runs = []
        for vehicle in (BLUEROV, flat):
            plant = Plant(vehicle, start, integrator)
            runs.append([plant.step(command_n, DT_S).x12 for _ in range(250)])
        assert np.array(runs[0])[:, 2].min() > BLUEROV.surface_depth_m
        np.testing.assert_array_equal(runs[0], runs[1])


def armed(vehicle, mode: Mode, depth_m: float = 3.0, controller: str = "lqr"):
    core = AutopilotCore(vehicle, controller)
    plant = Plant(vehicle, at(depth_m))
    core.control_step(0, plant.state.x12)
    assert core.set_mode(mode).ok and core.arm().ok
    return core, plant


def fly(core: AutopilotCore, plant: Plant, seconds: float) -> np.ndarray:
    """Close the loop for `seconds`; the x12 after each step (n×12)."""
    states = []
    for _ in range(round(seconds / DT_S)):
        state = plant.state
        states.append(plant.step(core.control_step(round(state.t_s * 1e6), state.x12), DT_S).x12)
    return np.array(states)


def test_strafing_at_the_surface_keeps_the_hull_upright():
    """ArduSub's DiveManual lateral leg in MANUAL: full left stick with the throttle at 1600 µs (z stick
    -0.25, up), from the surface. The hull stays upright (under 10° of roll) and at the surface, and covers
    the leg's 68 m within its 100 s. The emerged part's buoyancy is lost on CO's vertical, so B's righting
    moment stays whole: losing it with the buoyancy rolled the hull 35° and pushed it under (in the SITL, with
    some yaw, it spun at the surface instead)."""
    core, plant = armed(BLUEROV, Mode.MANUAL, depth_m=0.052)
    assert core.set_manual_input(0.0, -1.0, -0.25, 0.0).ok
    states = fly(core, plant, 100.0)
    z = states[:, 2]
    assert np.degrees(np.abs(states[:, 3])).max() < 10
    assert np.abs(z - 0.052).max() < 0.03  # it bobs a few cm, no more
    assert math.hypot(*plant.state.pos_ned_m[:2]) > 68


@pytest.mark.parametrize("controller", ["lqr", "smc"])
def test_surface_mode_holds_at_the_presets_surface_without_leaving_the_water(controller):
    """SURFACE from 3 m: the target is the preset's surface depth (the hull's top at the water line, 12.7 cm);
    the vehicle climbs to it and stays, the hull under water all the while (LQR 1 cm below: its offset against
    the 0.98 N of excess weight), with no bobbing."""
    core, plant = armed(BLUEROV, Mode.SURFACE, controller=controller)
    z = fly(core, plant, 40.0)[:, 2]
    assert core.target.pos_ned_m[2] == BLUEROV.surface_depth_m == 0.127
    assert z.min() >= BLUEROV.surface_depth_m - 1e-9
    assert z[-1] == pytest.approx(BLUEROV.surface_depth_m, abs=0.015)
    assert np.ptp(z[-500:]) < 1e-6  # the last 10 s


def test_surface_mode_takes_the_pilots_surge_sway_and_yaw():
    """As ArduSub's SURFACE ("pilot has control for repositioning"): from 3 m with the forward stick at half
    (and the throttle stick full down, which the mode's depth overrules) the vehicle climbs to the surface as
    without it, moving forward at 0.6 m/s; the yaw stick turns it, and the heading is held where the pilot
    lets go."""
    core, plant = armed(BLUEROV, Mode.SURFACE)
    assert core.set_manual_input(0.5, 0.0, 1.0, 0.0).ok
    z = fly(core, plant, 30.0)[:, 2]
    assert core.target.pos_ned_m[2] == BLUEROV.surface_depth_m
    assert z[-1] == pytest.approx(BLUEROV.surface_depth_m, abs=0.03)
    assert plant.state.pos_ned_m[0] > 15.0 and abs(plant.state.pos_ned_m[1]) < 0.1
    assert core.set_manual_input(0.0, 0.0, 0.0, 0.2).ok
    fly(core, plant, 10.0)
    turned = plant.state.x12[5]
    assert turned > math.radians(40)  # right
    assert core.set_manual_input(0.0, 0.0, 0.0, 0.0).ok
    fly(core, plant, 10.0)
    assert abs(plant.state.x12[5] - turned) < math.radians(10)


def test_the_surface_depth_is_the_presets():
    """SURFACE_DEPTH defaults to the preset's surface; a target above it is refused, one at it is taken."""
    for vehicle, cm in ((BLUEROV, -12.7), (PAPER_AUV, -50.0)):
        core = AutopilotCore(vehicle, "lqr")
        core.control_step(0, at(5.0).x12)
        assert core.set_mode(Mode.GUIDED).ok
        params, _ = params_for_core(core)
        assert params.value("SURFACE_DEPTH") == pytest.approx(cm)
        above = core.set_target(Target(np.array([0.0, 0.0, vehicle.surface_depth_m - 0.01]), 0.0))
        assert not above.ok and above.reason == f"Target refused: above SURFACE_DEPTH {cm:g} cm"
        assert core.set_target(Target(np.array([0.0, 0.0, vehicle.surface_depth_m]), 0.0)).ok


def test_position_holds_stick_stops_at_the_surface_depth():
    """Full up stick in POSITION_HOLD moves the held depth up at PILOT_DEPTH_RATE and stops at SURFACE_DEPTH,
    as DEPTH_HOLD's does (it went on above the water, and the vehicle sat half out of it)."""
    core, plant = armed(BLUEROV, Mode.POSITION_HOLD)
    assert core.set_manual_input(0.0, 0.0, -1.0, 0.0).ok
    z = fly(core, plant, 15.0)[:, 2]
    assert core.target.pos_ned_m[2] == BLUEROV.surface_depth_m
    assert z.min() >= BLUEROV.surface_depth_m - 1e-9


@pytest.mark.parametrize("mode", [Mode.DEPTH_HOLD, Mode.POSITION_HOLD])
def test_near_the_surface_the_depth_holds_upward_thrust_is_limited(mode):
    """20 cm below SURFACE_DEPTH, sinking at 1 m/s: the controller wants more than 28 % of the full-stick
    upward heave force (ArduSub's full throttle), SURFACE_MAX_THR 0.1 + 0.9 · 0.2 m / 1 m (ArduSub
    `ModeAlthold::control_depth`), and gets that much; with SURFACE_MAX_THR 1 (no limit) it gets what it
    wants. Deeper than 1 m, no limit."""

    def heave_n(depth_m: float, share: float) -> float:
        core = AutopilotCore(BLUEROV, "lqr")
        core.limits = dataclasses.replace(core.limits, surface_max_throttle=share)
        core.control_step(0, at(depth_m).x12)
        assert core.set_mode(mode).ok and core.arm().ok
        thrust = core.control_step(20_000, at(depth_m, 1.0).x12)
        return float((BLUEROV.thrusters.allocation @ thrust)[2])

    full_up_n = float(pilot_wrench_scale(BLUEROV)[2])  # 159.4 N
    near = BLUEROV.surface_depth_m + 0.2
    assert heave_n(near, 1.0) < -0.3 * full_up_n  # what the controller wants
    assert heave_n(near, 0.1) == pytest.approx(-0.28 * full_up_n, rel=1e-6)
    deep = BLUEROV.surface_depth_m + 1.5
    assert heave_n(deep, 0.1) == heave_n(deep, 1.0)


@pytest.mark.parametrize("controller", ["lqr", "coc"])
def test_surface_without_depth_rises_to_the_surface_and_stays(controller):
    """The depth sensor fails 9.5 m deep in STABILIZE (every frame's z NaN from then on), SURFACE: ArduSub's
    nobaro SURFACE, 10 % of the full upward thrust (SFC_NOBARO_THST), knowing no depth. The plant's hull
    reaches the surface (CO above SURFACE_DEPTH: its top out of the water) within the autotest's 60 s and
    stays there, its last 30 s part out of the water and never all of it, level, no thrust nor state ever
    NaN. (SMC's heave damping holds the vehicle against so small a throttle, in STABILIZE too: it takes
    longer.)"""
    core, plant = armed(BLUEROV, Mode.STABILIZE, depth_m=9.5, controller=controller)
    states = []
    for k in range(round(100.0 / DT_S)):
        state = plant.state
        frame = state.x12.copy()
        frame[2] = np.nan
        if k == round(1.0 / DT_S):
            assert core.set_mode(Mode.SURFACE).ok
        thrust_n = core.control_step(round(state.t_s * 1e6), frame)
        assert np.all(np.isfinite(thrust_n)) and np.all(np.isfinite(core.x12))
        states.append(plant.step(thrust_n, DT_S).x12)
    z = np.array(states)[:, 2]
    reached_s = np.argmax(z < BLUEROV.surface_depth_m) * DT_S - 1.0
    assert 0 < reached_s < 60.0
    last = z[-round(30 / DT_S):]  # the hull in and out of the water, never out of it
    assert -BLUEROV.surface_depth_m < last.min() and last.max() < BLUEROV.surface_depth_m
    # level within 6°: coc rolls that much as its verticals break the surface, LQR within 0.1°
    assert np.abs(np.array(states)[-round(30 / DT_S):, 3:5]).max() < math.radians(6.0)
    assert core.mode is Mode.SURFACE and core.failsafe is None and core.x12[2] == 9.5
