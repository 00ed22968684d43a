"""The autopilot core closed around the plant in process: arming, modes, targets, missions, failsafe."""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control import ControlSettings, make_controller, tracking_error
from autopilot.control.allocation import Allocator, pilot_wrench_scale
from autopilot.core import CRITICAL, INFO, NOTICE, WARNING, AutopilotCore, Target, Waypoint
from autopilot.modes import FREE_XY, Setpoint, heading_frame
from autopilot.params import apply_params, params_for_core
from sim.model.vehicle import load_vehicle
from sim.plant import Plant, PlantState
from sim.scenario import paper_scenario
from sim.wire.names import CONTROLLERS, Mode

BLUEROV = load_vehicle("bluerov2-heavy")
PAPER_AUV = load_vehicle("paper-auv")
BLUEROV_DT_S = 1.0 / BLUEROV.control_rate_hz


def usec(t_s: float) -> int:
    return round(t_s * 1e6)


def fly(core: AutopilotCore, plant: Plant, steps: int, dt_s: float) -> list[np.ndarray]:
    """Close the loop for `steps` control steps of dt_s; returns the thrust commands [N]."""
    thrusts = []
    for _ in range(steps):
        state = plant.state
        thrusts.append(core.control_step(usec(state.t_s), state.x12).copy())
        plant.step(thrusts[-1], dt_s)
    return thrusts


DEEP = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)  # a pose well under the surface


def at_rest(pose=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)) -> PlantState:
    return PlantState.from_eta(np.array(pose, float), np.zeros(6))


def armed_core(vehicle=BLUEROV, controller="lqr", mode=Mode.GUIDED, pose=(0, 0, 0, 0, 0, 0),
               integrator="nonlinear", **kwargs) -> tuple[AutopilotCore, Plant]:
    core = AutopilotCore(vehicle, controller, **kwargs)
    plant = Plant(vehicle, at_rest(pose), integrator)
    core.control_step(0, plant.state.x12)
    assert core.set_mode(mode).ok
    assert core.arm().ok
    return core, plant


def snapshot(core: AutopilotCore) -> tuple:
    """Everything a request may change (events aside)."""
    return (
        core.armed, core.mode, core.target.pos_ned_m.tolist(), core.target.yaw_rad, core.controller_name,
        core.settings, core.failsafe, [dataclasses.astuple(w) for w in core.mission], core.mission_current,
        core.manual_input.tolist(), len(core.mission_reached),
    )


def assert_refused(core: AutopilotCore, request, *args):
    before = snapshot(core)
    result = request(*args)
    assert not result.ok
    assert 0 < len(result.reason) <= 50
    assert core.events[-1] == (WARNING, result.reason)
    assert repr(snapshot(core)) == repr(before)


# ---- requests and their refusals ------------------------------------------------------------------------


def test_arming_needs_state_from_a_live_sim_link_and_a_finite_state():
    core = AutopilotCore(BLUEROV, "lqr")
    assert_refused(core, core.arm)  # no state frame yet
    core.control_step(0, np.full(12, np.nan))
    assert_refused(core, core.arm)  # state not finite
    core.control_step(20_000, np.zeros(12))
    core.set_sim_link(False)
    assert_refused(core, core.arm)
    core.set_sim_link(True)
    assert core.arm().ok and core.armed
    assert core.arm().ok  # already armed: nothing to do
    assert (INFO, "Armed") in core.events
    assert core.disarm().ok and not core.armed
    assert core.events[-1] == (INFO, "Disarmed")
    assert core.disarm().ok  # always allowed


def test_every_refused_request_leaves_the_state_unchanged():
    core, plant = armed_core(mode=Mode.POSITION_HOLD)
    fly(core, plant, 5, BLUEROV_DT_S)
    good = Waypoint(np.array([1.0, 0.0, 0.5]), 0.0, 1.0, 0.2)
    assert core.set_mission([good, good]).ok
    assert_refused(core, core.set_mode, "GUIDED")
    assert_refused(core, core.set_target, Target(np.array([1.0, 2.0, 3.0]), 0.0))  # not in GUIDED
    assert_refused(core, core.set_target_velocity, np.array([0.1, 0.0, 0.0]), 0.0)  # not in GUIDED
    assert_refused(core, core.set_attitude_target, 0.5, 0.0, 0.0)  # not in GUIDED nor DEPTH_HOLD
    core.set_mode(Mode.GUIDED)
    for vel, yaw in (([np.nan, 0.0, 0.0], 0.0), ([0.1, 0.0], 0.0), ([0.1, 0.0, 0.0], np.inf), ("up", 0.0)):
        assert_refused(core, core.set_target_velocity, vel, yaw)
    for bad in (
        Target(np.array([np.nan, 0.0, 0.0]), 0.0),
        Target(np.array([1.0, 2.0]), 0.0),
        Target(np.array([1.0, 2.0, 3.0]), np.inf),
        Target("here", 0.0),
        None,
    ):
        assert_refused(core, core.set_target, bad)
    for sticks in ((2.0, 0, 0, 0), (0, np.nan, 0, 0), (0, 0, "up", 0)):
        assert_refused(core, core.set_manual_input, *sticks)
    for angles in ((np.nan, 0.0, 0.0), (0.0, np.inf, 0.0), (0.0, 0.0, "north")):
        assert_refused(core, core.set_attitude_target, *angles)
    for bad in (
        [good, Waypoint(np.array([np.nan, 0.0, 0.0]), 0.0)],
        [Waypoint(np.array([1.0, 0.0, 0.0]), np.inf)],
        [Waypoint(np.array([1.0, 0.0, 0.0]), 0.0, hold_s=-1.0)],
        [Waypoint(np.array([1.0, 0.0, 0.0]), 0.0, acceptance_radius_m=-0.1)],
        [Waypoint(np.array([1.0, 0.0, 0.0]), 0.0, acceptance_radius_m=np.nan)],
        [good, "waypoint"],
        None,
    ):
        assert_refused(core, core.set_mission, bad)
    for seq in (-1, 2, True, 1.0, "1"):
        assert_refused(core, core.set_mission_current, seq)
    assert_refused(core, core.set_controller, "pid")
    for bad in (dict(riccati="bogus"), dict(r_weight=0.0), dict(q_diag=(1.0, 2.0)), dict(q_diag=(-1.0,) * 12),
                dict(smc_c=0.0), dict(coc_warmup="none"), dict(dt_s=0.0)):
        assert_refused(core, core.set_settings, dataclasses.replace(core.settings, **bad))
    assert_refused(core, core.set_settings, {"r_weight": 1.0})
    # an array, not a tuple
    assert_refused(core, core.set_settings, dataclasses.replace(core.settings, q_diag=np.ones(12)))
    core.set_mode(Mode.AUTO)
    assert_refused(core, core.set_mission, [])  # cannot clear the mission it is flying


def test_auto_is_refused_without_a_mission():
    core, _ = armed_core(mode=Mode.POSITION_HOLD)
    assert_refused(core, core.set_mode, Mode.AUTO)


def test_arming_and_entering_a_hold_hold_the_current_pose():
    pose = (1.0, -2.0, 3.0, 0.0, 0.0, 0.7)
    for mode in (Mode.POSITION_HOLD, Mode.GUIDED):
        core, plant = armed_core(mode=mode, pose=pose)
        assert core.target.pos_ned_m.tolist() == [1.0, -2.0, 3.0]
        assert core.target.yaw_rad == pytest.approx(0.7)
    assert (INFO, "Mode GUIDED") in core.events
    core.set_mode(Mode.MANUAL)
    assert core.set_manual_input(0.5, 0.0, 0.0, 0.0).ok
    fly(core, plant, 50, BLUEROV_DT_S)
    assert core.set_mode(Mode.POSITION_HOLD).ok
    assert core.target.pos_ned_m.tolist() == core.x12[:3].tolist()  # where it is now, not at arming
    assert core.target.pos_ned_m[0] > 1.05


# ---- the control step -------------------------------------------------------------------------------------


def test_guided_reaches_a_target_with_yaw_90_degrees():
    core, plant = armed_core()
    target = Target(np.array([2.0, 1.0, 1.0]), np.pi / 2)
    assert core.set_target(target).ok
    fly(core, plant, int(25 / BLUEROV_DT_S), BLUEROV_DT_S)
    state = plant.state
    assert np.linalg.norm(state.pos_ned_m - target.pos_ned_m) < 0.03
    assert state.euler_rad[2] == pytest.approx(np.pi / 2, abs=np.radians(1))
    assert np.abs(state.euler_rad[:2]).max() < np.radians(1)
    assert np.abs(state.nu_body).max() < 0.01


@pytest.mark.parametrize("controller", ["lqr", "coc-paper"])
def test_the_paper_experiment_through_the_core_is_its_controller_and_allocation_by_hand(controller):
    """The oracle is the experiment's loop written out: the controller and the allocator called directly on
    the plant's state, every thrust heard by the controller. The core, armed in GUIDED at the paper's target
    (yaw 0, no leash: the heading frame is the identity), must give exactly its wrenches and thrusts."""
    scenario = paper_scenario("current")
    vehicle = scenario.vehicle
    settings = ControlSettings.for_vehicle(vehicle, dt_s=scenario.dt_s, **scenario.control_overrides)
    assert settings.position_leash_m == np.inf

    def by_hand():
        control, allocator = make_controller(controller, vehicle, settings), Allocator(vehicle.thrusters)
        plant = Plant(vehicle, scenario.initial, "paper")
        for n in range(1, scenario.steps + 1):
            state = plant.state
            tau = control.step(state.x12, scenario.x_ref).tau
            thrust = allocator.allocate(tau)
            control.applied(thrust)
            yield tau, thrust
            plant.step(thrust, scenario.dt_s, scenario.environment(n, state.t_s))

    def through_the_core():
        core = AutopilotCore(vehicle, controller, settings)
        plant = Plant(vehicle, scenario.initial, "paper")
        core.control_step(0, plant.state.x12)
        assert core.set_mode(Mode.GUIDED).ok and core.arm().ok
        assert core.set_target(Target(scenario.target_pose[:3], scenario.target_pose[5])).ok
        for n in range(1, scenario.steps + 1):
            state = plant.state
            thrust = core.control_step(usec(state.t_s), state.x12)
            yield core.last_step.tau, thrust
            plant.step(thrust, scenario.dt_s, scenario.environment(n, state.t_s))

    expected, actual = zip(*by_hand(), strict=True), zip(*through_the_core(), strict=True)
    for wanted, got in zip(expected, actual, strict=True):
        np.testing.assert_array_equal(np.array(got), np.array(wanted))


def test_disarmed_or_failsafe_gives_zero_thrust_and_does_not_advance_the_controller():
    frames = [np.r_[0.3 * np.sin(0.1 * k), 0.1, 0.2, 0.0, 0.0, 0.05, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]
              for k in range(30)]
    core, _ = armed_core(controller="coc-paper")
    reference, _ = armed_core(controller="coc-paper")  # never sees the frames of the failsafe
    advanced, _ = armed_core(controller="coc-paper")  # sees them all, under control
    for k in range(25):
        advanced.control_step(usec(k * BLUEROV_DT_S), frames[k])
    for k in range(20):
        reference.control_step(usec(k * BLUEROV_DT_S), frames[k])
        core.control_step(usec(k * BLUEROV_DT_S), frames[k])
    core.set_sim_link(False)
    assert core.failsafe == "sim link lost" and core.events[-1] == (CRITICAL, "Failsafe: sim link lost")
    for k in range(20, 25):
        assert not core.control_step(usec(k * BLUEROV_DT_S), frames[k]).any()
        assert core.last_step is None and core.armed
    core.set_sim_link(True)
    assert core.failsafe is None and core.events[-1][0] == NOTICE
    for each in (core, reference, advanced):
        each.control_step(usec(25 * BLUEROV_DT_S), frames[25])
    np.testing.assert_array_equal(core.thrust_n, reference.thrust_n)
    # J_k reads the memory (τ and e of the step before), which the frames under control would have changed
    assert core.last_step.j_k == reference.last_step.j_k != advanced.last_step.j_k
    assert core.thrust_n.any()
    core.disarm()
    assert not core.thrust_n.any() and core.last_step is None  # at once, not at the next frame
    assert not core.control_step(usec(27 * BLUEROV_DT_S), frames[27]).any()


def test_a_non_finite_state_stops_the_thrusters_and_says_so_once():
    core, plant = armed_core(pose=DEEP)
    core.set_target(Target(np.array([1.0, 0.0, 10.0]), 0.0))
    assert core.control_step(20_000, plant.state.x12).any()
    bad = np.r_[np.nan, np.zeros(11)]
    for k in (2, 3):
        assert not core.control_step(k * 20_000, bad).any() and core.last_step is None
    assert [e for e in core.events if e[0] == CRITICAL] == [(CRITICAL, "State not finite: thrusters stopped")]
    assert core.control_step(4 * 20_000, plant.state.x12).any()  # and resumes on a good one


def test_plant_reset_clears_the_controller_memory():
    core, plant = armed_core(controller="coc-paper")
    fly(core, plant, 30, BLUEROV_DT_S)
    core.plant_reset()
    fresh, _ = armed_core(controller="coc-paper")
    x = plant.state.x12
    fresh.set_target(core.target)
    np.testing.assert_array_equal(core.control_step(0, x), fresh.control_step(0, x))
    assert core.last_step.j_k == fresh.last_step.j_k  # J_k reads the memory: none, as at the start


def test_leaving_manual_clears_the_controller_memory():
    core, plant = armed_core(controller="coc-paper")
    fly(core, plant, 30, BLUEROV_DT_S)
    core.set_mode(Mode.MANUAL)
    fly(core, plant, 5, BLUEROV_DT_S)
    core.set_mode(Mode.GUIDED)
    fresh = make_controller("coc-paper", BLUEROV, core.settings)
    state = plant.state
    core.control_step(usec(state.t_s), state.x12)
    hold = Setpoint(core.target.pos_ned_m, core.target.yaw_rad, np.zeros(12, bool), np.zeros(6))
    expected = fresh.step(*heading_frame(state.x12, hold))
    np.testing.assert_array_equal(core.last_step.tau, expected.tau)
    assert core.last_step.j_k == expected.j_k  # J_k reads the memory: none, as at the start


def test_retargeting_keeps_the_controller_memory():
    """The core's steps equal one COC stepped without interruption through the target change."""
    core, plant = armed_core(controller="coc-paper", pose=DEEP)
    coc = make_controller("coc-paper", BLUEROV, core.settings)
    for target in (Target(np.array([0.5, 0.0, 10.2]), 0.0), Target(np.array([0.0, 0.5, 10.0]), 1.0)):
        core.set_target(target)
        for _ in range(40):
            state = plant.state
            thrust = core.control_step(usec(state.t_s), state.x12)
            setpoint = Setpoint(target.pos_ned_m, target.yaw_rad, np.zeros(12, bool), np.zeros(6))
            expected = coc.step(*heading_frame(state.x12, setpoint)).tau
            np.testing.assert_array_equal(core.last_step.tau, expected)
            plant.step(thrust, BLUEROV_DT_S)


def step_still(core: AutopilotCore, x12: np.ndarray, t_s: float, until_s: float, dt_s: float) -> float:
    """Control steps on a vehicle that stays at x12, from sim time t_s to until_s; the sim time reached."""
    while t_s < until_s - 1e-9:
        t_s += dt_s
        core.control_step(usec(t_s), x12)
    return t_s


@pytest.mark.parametrize("dt_s", [BLUEROV_DT_S, 0.037])
def test_a_velocity_target_moves_the_target_for_3_s_of_sim_time(dt_s):
    """As ArduSub's GUIDED_VEL_TIMEOUT_MS, on the state frames' time_usec alone: 0.5 m/s set at t = 1 s moves
    the target 1.5 m, whatever the step, then it stays; the heading is the setpoint's."""
    x12 = np.zeros(12)
    x12[2] = 5.0
    core = AutopilotCore(BLUEROV, "lqr")
    core.control_step(0, x12)
    assert core.set_mode(Mode.GUIDED).ok and core.arm().ok
    set_s = t_s = step_still(core, x12, 0.0, 1.0, dt_s)
    assert core.set_target_velocity(np.array([0.5, 0.0, 0.0]), 0.3).ok
    moved_at = []  # the sim times of the steps that moved the target
    while t_s < 8.0:
        x = core.target.pos_ned_m[0]
        t_s = step_still(core, x12, t_s, t_s + dt_s, dt_s)
        if core.target.pos_ned_m[0] != x:
            moved_at.append(t_s)
    assert core.target.pos_ned_m.tolist() == pytest.approx([1.5, 0.0, 5.0], abs=1e-9)
    assert core.target.yaw_rad == 0.3
    assert moved_at[0] == pytest.approx(set_s + dt_s)  # from the next step on
    assert moved_at[-1] - set_s == pytest.approx(3.0, abs=dt_s)  # for 3 s of sim time, to a step


def test_a_velocity_target_is_clamped_restarted_and_ended():
    x12 = np.zeros(12)
    x12[2] = 5.0
    core = AutopilotCore(BLUEROV, "lqr")
    core.control_step(0, x12)
    assert core.set_mode(Mode.GUIDED).ok and core.arm().ok
    assert core.set_target_velocity(np.array([3e38, 0.0, 0.0]), 0.0).ok  # clamped to the limits' 1 m/s
    t_s = step_still(core, x12, 0.0, 2.0, BLUEROV_DT_S)
    assert core.target.pos_ned_m[0] == pytest.approx(2.0)
    assert core.set_target_velocity(np.array([0.0, 0.5, 0.0]), 0.0).ok  # a new one: 3 s from now
    t_s = step_still(core, x12, t_s, 10.0, BLUEROV_DT_S)
    assert core.target.pos_ned_m[:2].tolist() == pytest.approx([2.0, 1.5])
    assert core.set_target_velocity(np.array([0.0, 0.5, 0.0]), 0.0).ok
    t_s = step_still(core, x12, t_s, 11.0, BLUEROV_DT_S)
    assert core.set_target(Target(np.array([0.0, 0.0, 5.0]), 0.0)).ok  # a position ends it
    t_s = step_still(core, x12, t_s, 12.0, BLUEROV_DT_S)
    assert core.target.pos_ned_m.tolist() == [0.0, 0.0, 5.0]
    assert core.set_target_velocity(np.array([0.0, 0.0, 0.5]), 0.0).ok
    assert core.set_mode(Mode.POSITION_HOLD).ok and core.set_mode(Mode.GUIDED).ok  # so does a mode change
    step_still(core, x12, t_s, 13.0, BLUEROV_DT_S)
    assert core.target.pos_ned_m.tolist() == [0.0, 0.0, 5.0]


def test_heading_frame_is_the_identity_at_yaw_0_and_rotates_the_position_error():
    x12 = np.arange(12.0) / 10
    setpoint = Setpoint(np.array([1.0, 2.0, 3.0]), 0.0, np.zeros(12, bool), np.zeros(6))
    x_h, ref_h = heading_frame(x12, setpoint)
    np.testing.assert_array_equal(x_h, x12)
    np.testing.assert_array_equal(ref_h, np.r_[1.0, 2.0, 3.0, np.zeros(9)])
    # target heading east: 1 m east of it is 1 m ahead, and the vehicle heading east has zero yaw error
    east = Setpoint(np.array([0.0, 0.0, 0.0]), np.pi / 2, np.zeros(12, bool), np.zeros(6))
    x_h, _ = heading_frame(np.r_[0.0, 1.0, 0.0, 0.0, 0.0, np.pi / 2, np.zeros(6)], east)
    np.testing.assert_allclose(x_h[:6], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-15)


def test_a_tilted_setpoint_is_seen_from_its_own_attitude():
    """Upside down (roll 180°) facing east: the vehicle there has zero attitude error, and 1 m too deep is an
    error of -1 m along its body z (which points up), so a body force still corrects it; its free velocities
    are the heading frame's (the depth rate stays held)."""
    setpoint = Setpoint(np.array([0.0, 0.0, 5.0]), np.pi / 2, FREE_XY, np.zeros(6), roll_rad=np.pi)
    x12 = np.r_[0.0, 0.0, 6.0, np.pi, 0.0, np.pi / 2, 0.3, 0.2, 0.1, np.zeros(3)]
    x_h, ref_h = heading_frame(x12, setpoint)
    np.testing.assert_allclose(tracking_error(x_h, ref_h)[:9], [0, 0, -1.0, 0, 0, 0, 0, 0, 0.1], atol=1e-12)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_attitude_targets_tilt_in_guided_and_depth_hold_and_lapse_level(controller):
    """As ArduSub: GUIDED scales a 90° roll to ANGLE_MAX's 45°, holds it ±5° with the position, and levels
    1 s after the last target; DEPTH_HOLD rolls upside down, holds the depth, and levels 5 s after it. Every
    controller, though linearised about level (`smc` is the slowest: ~6 s to 180° and back)."""
    for mode, roll_deg, held_deg, lapse_s in ((Mode.GUIDED, 90, 45, 1.0), (Mode.DEPTH_HOLD, 180, 180, 5.0)):
        core, plant = armed_core(mode=mode, pose=(0, 0, 5, 0, 0, 0), controller=controller)
        for _ in range(10):  # 10 s, a target a second
            assert core.set_attitude_target(math.radians(roll_deg), 0.0, 0.0).ok
            fly(core, plant, round(1.0 / BLUEROV_DT_S), BLUEROV_DT_S)
        roll = math.degrees(plant.state.x12[3])
        assert abs(math.remainder(roll - held_deg, 360)) < 5, (mode, roll)
        assert core.set_attitude_target(math.radians(roll_deg), 0.0, 0.0).ok  # the last one
        # DEPTH_HOLD holds no horizontal position: smc's slow roll over drifts 1.24 m, the others' < 0.3 m
        assert np.linalg.norm(plant.state.x12[:3] - [0, 0, 5]) < (0.1 if mode is Mode.GUIDED else 1.5)
        fly(core, plant, round((lapse_s - 0.1) / BLUEROV_DT_S), BLUEROV_DT_S)
        assert abs(math.remainder(math.degrees(plant.state.x12[3]) - held_deg, 360)) < 10, mode
        fly(core, plant, round(8.0 / BLUEROV_DT_S), BLUEROV_DT_S)
        assert abs(math.degrees(plant.state.x12[3])) < 5, mode
        assert abs(plant.state.x12[2] - 5.0) < 0.1


# ---- missions -------------------------------------------------------------------------------------------


def test_auto_flies_a_three_waypoint_mission_in_order():
    core, plant = armed_core(mode=Mode.POSITION_HOLD)
    mission = [
        Waypoint(np.array([1.0, 0.0, 0.5]), 0.0, hold_s=2.0, acceptance_radius_m=0.0),  # default radius 0.5 m
        Waypoint(np.array([1.0, 1.0, 0.5]), np.nan, hold_s=0.0, acceptance_radius_m=0.1),
        Waypoint(np.array([0.0, 1.0, 1.0]), np.pi / 2, hold_s=1.0, acceptance_radius_m=0.1),
    ]
    assert core.set_mission(mission).ok
    assert core.set_mode(Mode.AUTO).ok
    assert not core.mission_complete
    reached_at = {}
    yaw_of_1 = None
    for _ in range(int(40 / BLUEROV_DT_S)):
        fly(core, plant, 1, BLUEROV_DT_S)
        if yaw_of_1 is None and core.mission_current == 1:
            yaw_of_1, plant_yaw_at_1 = core.target.yaw_rad, core.x12[5]
        while core.mission_reached:
            seq = core.mission_reached.popleft()
            reached_at[seq] = plant.state.t_s
            radius = mission[seq].acceptance_radius_m or 0.5
            assert np.linalg.norm(plant.state.pos_ned_m - mission[seq].pos_ned_m) <= radius + 0.01
        if (NOTICE, "Mission complete") in core.events:
            break
    texts = [text for _, text in core.events if text.startswith(("Reached", "Mission"))]
    assert texts == ["Reached waypoint #0", "Reached waypoint #1", "Reached waypoint #2", "Mission complete"]
    assert list(reached_at) == [0, 1, 2] and core.mission_complete
    assert yaw_of_1 == pytest.approx(plant_yaw_at_1, abs=1e-12)  # nan: the yaw it had when #1 started
    assert reached_at[1] - reached_at[0] > 2.0  # held waypoint 0 for its hold_s before going on
    assert core.mission_current == 2
    fly(core, plant, int(10 / BLUEROV_DT_S), BLUEROV_DT_S)  # and holds at the last one
    assert np.linalg.norm(plant.state.pos_ned_m - mission[2].pos_ned_m) < 0.03
    assert plant.state.euler_rad[2] == pytest.approx(np.pi / 2, abs=np.radians(1))
    assert not core.mission_reached
    assert core.set_mission_current(0).ok and not core.mission_complete  # flown again


def test_set_mission_current_restarts_from_that_waypoint():
    core, plant = armed_core(mode=Mode.POSITION_HOLD, pose=DEEP)
    mission = [Waypoint(np.array([5.0, 0.0, 10.0]), 0.0), Waypoint(np.array([0.0, 0.0, 10.3]), 0.0)]
    core.set_mission(mission)
    assert core.set_mission_current(1).ok
    core.set_mode(Mode.AUTO)
    assert core.target.pos_ned_m.tolist() == [0.0, 0.0, 10.3]
    fly(core, plant, int(5 / BLUEROV_DT_S), BLUEROV_DT_S)
    assert list(core.mission_reached) == [1]


# ---- pilot modes -------------------------------------------------------------------------------------------


def test_the_sticks_act_in_the_pilot_modes_only():
    pilot_modes = [Mode.MANUAL, Mode.STABILIZE, Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.SURFACE]
    assert [m for m in Mode if m.pilot] == pilot_modes


def test_manual_maps_full_stick_to_the_largest_wrench_the_thrusters_give():
    scale = pilot_wrench_scale(BLUEROV)
    core, _ = armed_core(mode=Mode.MANUAL)
    B, lo, hi = BLUEROV.thrusters.allocation, BLUEROV.thrusters.min_thrust_n, BLUEROV.thrusters.max_thrust_n
    for axis, stick in ((0, 0), (1, 1), (2, 2), (5, 3)):
        at_limit = False
        for sign in (1.0, -1.0):
            sticks = np.zeros(4)
            sticks[stick] = sign
            assert core.set_manual_input(*sticks).ok
            thrust = core.control_step(core.time_usec + 20_000, np.zeros(12))
            np.testing.assert_allclose(B @ thrust, sign * scale[axis] * np.eye(6)[axis], atol=1e-9)
            assert np.all(thrust <= hi + 1e-9) and np.all(thrust >= lo - 1e-9)
            at_limit |= bool(np.any(np.isclose(thrust, hi) | np.isclose(thrust, lo)))
        assert at_limit  # no more is available along that axis, in one of its directions


def test_manual_full_surge_on_unlimited_thrusters_drives_one_metre_per_second():
    core, plant = armed_core(vehicle=PAPER_AUV, mode=Mode.MANUAL, integrator="paper")
    core.set_manual_input(1.0, 0.0, 0.0, 0.0)
    fly(core, plant, 60, 1.0)
    assert plant.state.nu_body[0] == pytest.approx(1.0, rel=0.05)  # 1 m/s against the surge damping alone


def test_stabilize_holds_attitude_while_the_pilot_drives_and_yaws():
    core, plant = armed_core(mode=Mode.STABILIZE, pose=(0, 0, 1.0, 0, 0, 0.3))
    core.set_manual_input(0.5, 0.0, 0.0, 0.0)
    fly(core, plant, int(3 / BLUEROV_DT_S), BLUEROV_DT_S)
    assert plant.state.pos_ned_m[0] > 0.5  # it goes forward
    assert plant.state.euler_rad[2] == pytest.approx(0.3, abs=np.radians(1))
    core.set_manual_input(0.0, 0.0, 0.0, 0.1)
    fly(core, plant, int(0.5 / BLUEROV_DT_S), BLUEROV_DT_S)
    yaw_released = plant.state.euler_rad[2]
    assert 0.3 + np.radians(10) < yaw_released < 0.3 + np.radians(90)  # yaw input turns it
    core.set_manual_input(0.0, 0.0, 0.0, 0.0)
    fly(core, plant, int(3 / BLUEROV_DT_S), BLUEROV_DT_S)
    assert plant.state.euler_rad[2] == pytest.approx(core.target.yaw_rad, abs=np.radians(1))
    assert abs(core.target.yaw_rad - yaw_released) < np.radians(3)  # held where the pilot let go (± a step)
    assert np.abs(plant.state.euler_rad[:2]).max() < np.radians(2)


def test_depth_hold_holds_depth_and_the_pilot_changes_it_at_a_rate():
    core, plant = armed_core(mode=Mode.DEPTH_HOLD, pose=(0, 0, 1.0, 0, 0, 0), depth_rate_m_s=0.2)
    core.set_manual_input(0.6, 0.0, 0.0, 0.0)
    fly(core, plant, int(4 / BLUEROV_DT_S), BLUEROV_DT_S)
    assert plant.state.pos_ned_m[0] > 1.0
    assert plant.state.pos_ned_m[2] == pytest.approx(1.0, abs=0.03)
    core.set_manual_input(0.0, 0.0, 1.0, 0.0)  # full down for 2 s: 0.4 m deeper
    fly(core, plant, int(2 / BLUEROV_DT_S), BLUEROV_DT_S)
    assert core.target.pos_ned_m[2] == pytest.approx(1.4, abs=1e-6)
    core.set_manual_input(0.0, 0.0, 0.0, 0.0)
    fly(core, plant, int(3 / BLUEROV_DT_S), BLUEROV_DT_S)
    assert plant.state.pos_ned_m[2] == pytest.approx(1.4, abs=0.03)


# ---- switching controllers ---------------------------------------------------------------------------------


def max_thrust_jump_around_a_switch(blend_s: float, switch) -> float:
    """Largest step-to-step thrust change [N] when `switch` happens with a 0.1 m error, below saturation."""
    core, plant = armed_core(controller="lqr", blend_s=blend_s, pose=DEEP)
    core.set_target(Target(np.array([0.1, 0.0, 10.1]), 0.0))
    before = fly(core, plant, 5, BLUEROV_DT_S)
    assert switch(core).ok
    after = fly(core, plant, int(1.5 / BLUEROV_DT_S), BLUEROV_DT_S)
    thrusts = np.array(before + after)
    thrusters = BLUEROV.thrusters
    assert np.all(thrusts < thrusters.max_thrust_n) and np.all(thrusts > thrusters.min_thrust_n)
    return np.abs(np.diff(thrusts, axis=0)).max()


@pytest.mark.parametrize(
    "switch",
    [lambda core: core.set_controller("smc"),
     lambda core: core.set_settings(dataclasses.replace(core.settings, r_weight=1.0))],
    ids=["controller", "settings"],
)
def test_switching_crossfades_the_thrust(switch):
    direct = max_thrust_jump_around_a_switch(0.0, switch)
    blended = max_thrust_jump_around_a_switch(1.0, switch)
    assert blended < 0.2 * direct
    assert direct > 2.0  # N: the jump the crossfade removes


def test_the_crossfade_ends_on_the_new_controller_alone():
    core, plant = armed_core(controller="lqr", blend_s=0.5)
    core.set_target(Target(np.array([0.3, 0.0, 0.2]), 0.0))
    fly(core, plant, 10, BLUEROV_DT_S)
    assert core.set_controller("smc").ok and core.events[-1] == (INFO, "Controller smc")
    fly(core, plant, int(0.5 / BLUEROV_DT_S) + 1, BLUEROV_DT_S)
    smc = make_controller("smc", BLUEROV, core.settings)
    state = plant.state
    core.control_step(usec(state.t_s), state.x12)
    setpoint = Setpoint(core.target.pos_ned_m, 0.0, np.zeros(12, bool), np.zeros(6))
    np.testing.assert_array_equal(core.last_step.tau, smc.step(*heading_frame(state.x12, setpoint)).tau)


def test_a_switch_while_disarmed_takes_effect_at_once():
    core = AutopilotCore(BLUEROV, "lqr")
    core.control_step(0, np.zeros(12))
    assert core.set_controller("smc").ok and core.controller_name == "smc"
    core.arm()
    x12 = np.r_[0.2, np.zeros(11)]
    core.control_step(20_000, x12)
    smc = make_controller("smc", BLUEROV, core.settings)
    hold = Setpoint(np.zeros(3), 0.0, np.zeros(12, bool), np.zeros(6))
    np.testing.assert_array_equal(core.last_step.tau, smc.step(*heading_frame(x12, hold)).tau)


# ---- a failed depth sensor: the depth alone unknown (ArduSub's failsafe_sensors_check, nobaro SURFACE) ---


def without_depth(x12: np.ndarray) -> np.ndarray:
    """The state frame of a failed depth sensor: z NaN, MAVLink's unknown."""
    frame = np.array(x12, float)
    frame[2] = math.nan
    return frame


def test_a_nan_depth_alone_is_an_unknown_depth_not_a_controller_fault():
    """STABILIZE 10 m deep: a frame whose z alone is NaN keeps the controller flying on the last known depth
    (no fault, no "State not finite"), says "Depth sensor error!" once; any other NaN is still the fault path;
    a depth again ends it."""
    core, plant = armed_core(mode=Mode.STABILIZE, pose=DEEP)
    for k in (1, 2, 3):
        thrust = core.control_step(k * 20_000, without_depth(plant.state.x12))
        assert np.all(np.isfinite(thrust)) and core.last_step is not None
        assert np.all(np.isfinite(core.last_step.tau))
    assert core.failsafe is None and not core.depth_known and core.x12[2] == 10.0
    assert [e for e in core.events if e[0] == CRITICAL] == [(CRITICAL, "Depth sensor error!")]
    bad = without_depth(plant.state.x12)
    bad[0] = math.nan
    assert not core.control_step(4 * 20_000, bad).any() and core.last_step is None
    assert core.events[-1] == (CRITICAL, "State not finite: thrusters stopped")
    core.control_step(5 * 20_000, plant.state.x12)
    assert core.depth_known and core.mode is Mode.STABILIZE


@pytest.mark.parametrize("mode", [Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.GUIDED, Mode.SURFACE])
def test_losing_the_depth_leaves_a_depth_mode_for_manual(mode):
    core, plant = armed_core(mode=mode, pose=DEEP)
    core.control_step(20_000, without_depth(plant.state.x12))
    assert core.mode is Mode.MANUAL and core.armed
    assert list(core.events)[-2:] == [(CRITICAL, "Depth sensor error!"), (INFO, "Mode MANUAL")]


def test_without_depth_the_depth_modes_and_arming_are_refused_as_ardusub_says():
    """ArduSub's `control_check_barometer` text, then the refusal (its "need alt estimate": the depth here);
    nothing changes. Disarmed, arming is refused too (ArduPilot's barometer pre-arm check)."""
    core, plant = armed_core(mode=Mode.STABILIZE, pose=DEEP)
    core.control_step(20_000, without_depth(plant.state.x12))
    for mode in (Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.GUIDED, Mode.AUTO, Mode.CIRCLE):
        if mode is Mode.AUTO:
            assert core.set_mission([Waypoint(np.array([0.0, 0.0, 10.0]), 0.0)]).ok
        assert_refused(core, core.set_mode, mode)
        assert core.events[-2] == (WARNING, "Depth sensor error.")
        assert core.events[-1][1] == f"Mode change failed: {mode.value} need depth"
    assert core.set_mode(Mode.MANUAL).ok and core.disarm().ok
    assert_refused(core, core.arm)
    assert core.events[-1][1] == "Arm: depth sensor not healthy"


def test_arming_skipchk_barometer_bit_alone_skips_the_depth_check():
    """ARMING_SKIPCHK (ArduPilot's bits, default 0: none skipped): bit 1, Barometer, arms without a depth in
    MANUAL; the other bits name checks Tidehold does not have, and change nothing."""
    core, plant = armed_core(mode=Mode.MANUAL, pose=DEEP)
    core.control_step(20_000, without_depth(plant.state.x12))
    assert core.disarm().ok
    params, _ = params_for_core(core)
    for skipped, arms in ((0b1111_1111_1111_1111_1101, False), (0b10, True)):
        assert params.set("ARMING_SKIPCHK", skipped) == ""
        assert apply_params(params, core, ["ARMING_SKIPCHK"]) == ""
        assert core.arm().ok is arms and core.armed is arms
    assert "ARMING_SKIPCHK" in params.set("ARMING_SKIPCHK", -1)  # ArduPilot's "all": refused, as out of range


def test_surface_without_depth_pushes_up_at_sfc_nobaro_thst_as_stabilize_at_that_throttle():
    """Nobaro SURFACE is STABILIZE with ArduSub's fixed throttle 0.5 + SFC_NOBARO_THST · 0.005 (10 %: the
    up stick at 0.1) and no pilot: thrust for thrust the same, the depth error zero; SFC_NOBARO_THST
    sets it (−100…100, default 10)."""
    surfacing, plant = armed_core(mode=Mode.STABILIZE, pose=DEEP)
    stabilize, _ = armed_core(mode=Mode.STABILIZE, pose=DEEP)
    assert stabilize.set_manual_input(0.0, 0.0, -0.1, 0.0).ok
    for core in (surfacing, stabilize):
        core.control_step(20_000, without_depth(plant.state.x12))
    assert surfacing.set_mode(Mode.SURFACE).ok
    assert list(surfacing.events)[-2:] == [(WARNING, "Depth sensor error."), (INFO, "Mode SURFACE")]
    frame = without_depth(plant.state.x12)
    thrust_n = surfacing.control_step(40_000, frame)
    np.testing.assert_array_equal(thrust_n, stabilize.control_step(40_000, frame))
    params, _ = params_for_core(surfacing)
    definition = next(d for d in params.defs if d.name == "SFC_NOBARO_THST")
    assert (definition.default, definition.min, definition.max) == (10.0, -100.0, 100.0)
    assert params.set("SFC_NOBARO_THST", 25.0) == ""
    assert apply_params(params, surfacing, ["SFC_NOBARO_THST"]) == ""
    assert surfacing.surface_nobaro_thrust_pct == 25.0
