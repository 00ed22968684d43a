"""Sanity of the Fossen model and the plant's integrators, against analytic and reference values."""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

from autopilot.control.allocation import Allocator
from sim.experiment.run import run
from sim.model.dynamics import VehicleDynamics, coriolis_from_mass
from sim.model.kinematics import (
    euler_from_quat,
    euler_rate_matrix,
    kinematics_matrix,
    quat_rate,
    rotation_from_euler,
    rotation_from_quat,
    wrap_angle,
)
from sim.model.rigid_body import RigidBody
from sim.model.vehicle import load_vehicle
from sim.plant import Environment, Plant, PlantState
from sim.scenario import paper_scenario

PRESETS = ["paper-auv", "bluerov2-heavy"]

# docs/reference.md, the thrust allocation: pinv(B_a) of the authors' TA, rows F1 … F8, columns X Y Z K M N.
PAPER_PINV_B = np.array(
    [
        [0.5, 0, 0, 0, -0.60606, 0],
        [0.5, 0, 0, 0, 0.60606, 0],
        [0, 0, 0.25, -0.1, -0.75758, 0],
        [0, 0, 0.25, -0.1, 0.75758, 0],
        [0, 0, 0.25, 0.1, -0.75758, 0],
        [0, 0, 0.25, 0.1, 0.75758, 0],
        [0, 0.52, 0, 0, 0, -0.2],
        [0, 0.48, 0, 0, 0, 0.2],
    ]
)

# The BlueROV2 Heavy allocation in ArduSub's sign convention, columns MOT1 … MOT8: B = [d; r × d] of the
# preset's thrusters (von Benzon's placements), negated to ArduSub's positive motor output.
BLUEROV2_ALLOCATION = np.array(
    [
        [-0.7071, -0.7071, 0.7071, 0.7071, 0, 0, 0, 0],
        [0.7071, -0.7071, 0.7071, -0.7071, 0, 0, 0, 0],
        [0, 0, 0, 0, 1, 1, 1, 1],
        [-0.0601, 0.0601, -0.0601, 0.0601, 0.218, -0.2178, 0.2176, -0.218],
        [-0.0601, -0.0601, 0.0601, 0.0601, -0.12, -0.1204, 0.1208, 0.12],
        [0.1888, -0.1887, -0.1886, 0.1888, 0, 0, 0, 0],
    ]
)


def without_restoring(vehicle):
    """The vehicle with g(η) ≡ 0: buoyancy equal to weight, acting at the centre of gravity."""
    return dataclasses.replace(vehicle, buoyancy_n=vehicle.weight_n, r_b_m=vehicle.r_g_m.copy())


def without_damping(vehicle):
    return dataclasses.replace(vehicle, linear_damping=np.zeros((6, 6)), quadratic_damping=np.zeros(6))


def random_nu(rng, size=None):
    return rng.normal(size=(size or 1, 6)) * np.array([1.0, 1.0, 1.0, 0.5, 0.5, 0.5])


@pytest.mark.parametrize("preset", PRESETS)
def test_coriolis_is_skew_symmetric(preset):
    dyn = VehicleDynamics(load_vehicle(preset))
    pairs = zip(random_nu(np.random.default_rng(0), 20), random_nu(np.random.default_rng(1), 20), strict=True)
    for nu, nu_r in pairs:
        C = dyn.coriolis(nu, nu_r)
        np.testing.assert_allclose(C, -C.T, atol=1e-12)
        assert abs(nu @ dyn.coriolis(nu) @ nu) <= 1e-9 * np.abs(dyn.coriolis(nu)).max()


@pytest.mark.parametrize("preset", PRESETS)
def test_fast_acceleration_equals_the_matrix_model(preset):
    """ν̇ of the plant's float path = M⁻¹(τ + M_A ν̇_c - C_RB(ν)ν - C_A(ν_r)ν_r - D(ν_r)ν_r - g), built from the
    matrices C(ν), D(ν), g(η) the controllers use (Fossen eq. 10.1 with ν̇_c = [-ω × v_c; 0])."""
    dyn = VehicleDynamics(load_vehicle(preset))
    rng = np.random.default_rng(2)
    for nu in random_nu(rng, 10):
        R = rotation_from_euler(*rng.normal(size=3))
        tau, current = rng.normal(size=6) * 100, rng.normal(size=3)
        v_c = R.T @ current
        nu_r = nu - np.concatenate([v_c, np.zeros(3)])
        nu_c_dot = np.concatenate([-np.cross(nu[3:], v_c), np.zeros(3)])
        rhs = (
            tau
            + dyn.M_a @ nu_c_dot
            - coriolis_from_mass(dyn._C_rb_source, nu) @ nu
            - coriolis_from_mass(dyn._C_a_source, nu_r) @ nu_r
            - dyn.damping(nu_r) @ nu_r
            - dyn.restoring(R)
        )
        nu_dot = dyn.acceleration(nu, R, tau, current)
        np.testing.assert_allclose(nu_dot, dyn.M_inv @ rhs, rtol=1e-12, atol=1e-12)


def with_offset_gravity(vehicle):
    """The vehicle with r_g off the origin: M_RB gets off-diagonal m S(r_g) blocks (Fossen eq. 3.44)."""
    return dataclasses.replace(vehicle, r_g_m=np.array([0.01, -0.02, 0.05]))


@pytest.mark.parametrize("preset", PRESETS)
def test_float_builders_equal_the_matrix_forms(preset):
    """C(ν), C(ν) + D(ν) and J(η) built from floats are the matrix kernels' to the bit on the presets (their
    Coriolis sources are diagonal: no sum whose order could differ), and to rounding with an offset r_g."""
    rng = np.random.default_rng(5)
    for vehicle, rtol in ((load_vehicle(preset), 0.0), (with_offset_gravity(load_vehicle(preset)), 1e-14)):
        dyn = VehicleDynamics(vehicle)
        for nu, nu_r in zip(random_nu(rng, 10), random_nu(rng, 10), strict=True):
            C = coriolis_from_mass(dyn._C_rb_source, nu) + coriolis_from_mass(dyn._C_a_source, nu_r)
            np.testing.assert_allclose(dyn.coriolis(nu, nu_r), C, rtol=rtol, atol=rtol * np.abs(C).max())
            CD = dyn.coriolis(nu) + dyn.damping(nu)
            assert np.array_equal(dyn.coriolis_plus_damping(nu), CD)
    eta = rng.normal(size=6)
    J = np.zeros((6, 6))
    J[:3, :3], J[3:, 3:] = rotation_from_euler(*eta[3:]), euler_rate_matrix(*eta[3:5])
    assert np.array_equal(kinematics_matrix(eta), J)


def test_float_coriolis_force_equals_the_matrix_form():
    """C_RB(ν)ν + C_A(ν_r)ν_r of the float path, with an offset r_g (off-diagonal M_RB)."""
    dyn = VehicleDynamics(with_offset_gravity(load_vehicle("bluerov2-heavy")))
    rng = np.random.default_rng(7)
    for nu, current in zip(random_nu(rng, 10), rng.normal(size=(10, 3)), strict=True):
        nu_r = nu - np.concatenate([current, np.zeros(3)])
        expected = (
            coriolis_from_mass(dyn._C_rb_source, nu) @ nu + coriolis_from_mass(dyn._C_a_source, nu_r) @ nu_r
        )
        actual = dyn.coriolis_force(nu.tolist(), current.tolist())
        np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12)


DEEP_M = 50.0  # deeper than any hull or thruster reaches from its centre (random depths about 0 move here)
DEEP_ETA = np.array([0.0, 0.0, DEEP_M, 0.0, 0.0, 0.0])


def test_float_kinematics_equal_the_kinematics_module():
    rng = np.random.default_rng(3)
    dyn = VehicleDynamics(load_vehicle("bluerov2-heavy"))
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    nu = rng.normal(size=6)
    x_dot = RigidBody(dyn).derivative_function([0.0] * 6, None)(DEEP_M, *q, *nu)
    np.testing.assert_allclose(x_dot[:3], rotation_from_quat(q) @ nu[:3], atol=1e-14)
    np.testing.assert_allclose(x_dot[3:7], quat_rate(q, nu[3:]), atol=1e-14)


@pytest.mark.parametrize("preset", PRESETS)
def test_float_model_equals_nu_dot(preset):
    """The nonlinear integrator's written-out ν̇ is `VehicleDynamics.nu_dot` (paper-auv: off-diagonal M⁻¹,
    D_L and M_RB; both in a current and in still water)."""
    dyn = VehicleDynamics(load_vehicle(preset))
    rng = np.random.default_rng(10)
    for nu, current in zip(random_nu(rng, 10), rng.normal(size=(10, 3)), strict=True):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R, tau = rotation_from_quat(q), (rng.normal(size=6) * 50).tolist()
        for c in (current, None):
            f = RigidBody(dyn).derivative_function(tau, None if c is None else c.tolist())
            x_dot = f(DEEP_M, *q, *nu)
            expected = dyn.acceleration(nu, R, np.array(tau), c)
            np.testing.assert_allclose(x_dot[7:], expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("preset", PRESETS)
def test_float_model_near_the_surface_is_nu_dot_less_the_lost_buoyancy(preset):
    """Where the hull emerges, the written-out ν̇ is `nu_dot` with g(η) + `surface_restoring`; under water and
    out of it whole, the lost buoyancy is none and all of B."""
    vehicle = load_vehicle(preset)
    dyn = VehicleDynamics(vehicle)
    rng = np.random.default_rng(11)
    for nu, depth in zip(random_nu(rng, 10), rng.uniform(-vehicle.hull_height_m, vehicle.hull_height_m, 10),
                         strict=True):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R, tau = rotation_from_quat(q), rng.normal(size=6) * 50
        surface = dyn.surface_restoring(depth, R[2].tolist())
        x_dot = RigidBody(dyn).derivative_function(tau.tolist(), None)(depth, *q, *nu)
        expected = dyn.acceleration(nu, R, tau - (0.0 if surface is None else np.array(surface)))
        np.testing.assert_allclose(x_dot[7:], expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
    down = [0.0, 0.0, 1.0]
    assert dyn.surface_restoring(vehicle.surface_depth_m, down) is None
    assert dyn.surface_restoring(-vehicle.surface_depth_m, down)[2] == pytest.approx(-vehicle.buoyancy_n)
    assert dyn.surface_restoring(0.0, down)[2] == pytest.approx(-vehicle.buoyancy_n / 2)


@pytest.mark.parametrize("preset", PRESETS)
def test_coriolis_does_no_work(preset):
    """With τ = 0 and g = 0 the inertial power is the damping's only: νᵀ(M ν̇) = -νᵀ D(ν) ν."""
    dyn = VehicleDynamics(without_restoring(load_vehicle(preset)))
    for nu in random_nu(np.random.default_rng(4), 10):
        nu_dot = dyn.acceleration(nu, np.eye(3), np.zeros(6))
        damping_power = nu @ dyn.damping(nu) @ nu
        assert nu @ dyn.M @ nu_dot == pytest.approx(-damping_power, rel=1e-9)


@pytest.mark.parametrize(
    "preset, dt_s, steps",
    [("paper-auv", 0.01, 300), ("paper-auv", 1.0, 20), ("bluerov2-heavy", 0.02, 1500)],
)
def test_kinetic_energy_never_grows(preset, dt_s, steps):
    """No input, no current, g = 0: ½νᵀMν only decays, over a long nonlinear run with rotation.

    For the symmetric M of bluerov2-heavy, d/dt ½νᵀMν = -νᵀDν ≤ 0 exactly. The paper's M is not symmetric
    (M_A's X_q̇ ≠ M_u̇), so d/dt ½νᵀMν = -νᵀDν - νᵀM_k ν̇ with M_k its skew part; the damping (D_s ≻ 0,
    λ_min ≈ 8.9e3) dominates the small M_k (‖M_k‖ ≈ 3.9), which is what this run checks. At the paper's 1 s
    step the run also checks the RK4 sub-steps: one RK4 step of 1 s would diverge (h·λ = 259).
    """
    vehicle = without_restoring(load_vehicle(preset))
    M = vehicle.mass_matrix
    for nu0 in random_nu(np.random.default_rng(5), 3):
        plant = Plant(vehicle, PlantState.from_eta(DEEP_ETA, nu0))
        energy = [0.5 * nu0 @ M @ nu0]
        for _ in range(steps):
            nu = plant.step(np.zeros(vehicle.thrusters.count), dt_s).nu_body
            energy.append(0.5 * nu @ M @ nu)
        assert np.all(np.diff(energy) <= 1e-12 * energy[0])
        assert energy[-1] < 0.5 * energy[0]


def test_kinetic_energy_is_conserved_without_damping():
    """bluerov2-heavy tumbling with no damping, no restoring and no input: Kirchhoff's equations conserve
    ½νᵀMν; RK4's drift over 60 s at 50 Hz stays far below a part in a million."""
    vehicle = without_damping(without_restoring(load_vehicle("bluerov2-heavy")))
    nu0 = np.array([0.3, -0.2, 0.1, 0.8, -0.5, 1.2])
    plant = Plant(vehicle, PlantState.from_eta(DEEP_ETA, nu0))
    M = vehicle.mass_matrix
    for _ in range(3000):
        state = plant.step(np.zeros(8), 0.02)
    assert 0.5 * state.nu_body @ M @ state.nu_body == pytest.approx(0.5 * nu0 @ M @ nu0, rel=1e-6)
    assert np.linalg.norm(state.quat) == pytest.approx(1.0, abs=1e-12)


def test_quaternion_stays_unit_and_follows_a_steady_spin():
    """A spin about a principal axis (ω = [0, 0, r], no damping or restoring) is an equilibrium of the
    rotational dynamics: yaw grows as r t, and the quaternion stays unit over 10 000 steps. RK4's phase error
    on q̇ = ½ q ⊗ [0, ω] is (r h / 2)⁵ / 120 per step in the quaternion, twice that in yaw: 6e-8 rad in all."""
    vehicle = without_damping(without_restoring(load_vehicle("bluerov2-heavy")))
    r, dt_s, steps = 1.3, 0.02, 10_000
    plant = Plant(vehicle, PlantState.from_eta(DEEP_ETA, [0, 0, 0, 0, 0, r]))
    for _ in range(steps):
        state = plant.step(np.zeros(8), dt_s)
        assert abs(np.linalg.norm(state.quat) - 1.0) < 1e-12
    rk4_phase_error = 2 * steps * (r * dt_s / 2) ** 5 / 120
    yaw = euler_from_quat(state.quat)[2]
    assert yaw == pytest.approx(wrap_angle(r * dt_s * steps), abs=1.2 * rk4_phase_error)


def test_terminal_sinking_speed():
    """bluerov2-heavy is 0.98 N heavy (W - B): with no thrust it sinks at the speed where damping balances it,
    (W - B) = X_w w + Z_w|w| w², from rest, upright (r_b above r_g keeps it so)."""
    vehicle = load_vehicle("bluerov2-heavy")
    net_n = vehicle.weight_n - vehicle.buoyancy_n
    d_lin, d_quad = vehicle.linear_damping[2, 2], vehicle.quadratic_damping[2]
    w_terminal = (-d_lin + np.sqrt(d_lin**2 + 4 * d_quad * net_n)) / (2 * d_quad)
    plant = Plant(vehicle, PlantState.from_eta(DEEP_ETA, np.zeros(6)))
    for _ in range(1500):
        state = plant.step(np.zeros(8), 0.02)
    assert state.nu_body[2] == pytest.approx(w_terminal, rel=1e-6)
    np.testing.assert_allclose(state.nu_body[[0, 1, 3, 4, 5]], 0.0, atol=1e-12)


@pytest.mark.parametrize("preset", PRESETS)
def test_allocation_round_trip(preset):
    allocator = Allocator(load_vehicle(preset).thrusters)
    for tau in np.random.default_rng(6).normal(size=(10, 6)):
        np.testing.assert_allclose(allocator.B @ allocator.B_pinv @ tau, tau, atol=1e-10)


def test_paper_allocation_pseudo_inverse_is_the_references():
    np.testing.assert_allclose(Allocator(load_vehicle("paper-auv").thrusters).B_pinv, PAPER_PINV_B, atol=1)


def test_bluerov2_allocation_from_geometry_is_ardusubs():
    allocation = load_vehicle("bluerov2-heavy").thrusters.allocation
    np.testing.assert_allclose(allocation, BLUEROV2_ALLOCATION, atol=1e-3)


def test_nonlinear_and_paper_integrators_agree_for_paper_auv():
    """40 steps of 1 s with LQR from the paper's initial state (5, 5, 10 m off, 1 m/s on each axis).

    The paper integrator freezes C(ν), D(ν) and J(η) over each 1 s step; RK4 (sub-stepped below the fastest
    damping mode, 259 1/s) does not. Their pose errors agree to a few cm on a ~10 m error and to 0.02 rad (the
    roll transient, excited through the frozen C(ν) at 1 m/s, differs most).
    """
    scenario = dataclasses.replace(paper_scenario("current"), steps=40)
    pose = ["e_x", "e_y", "e_z", "e_phi", "e_theta", "e_psi"]
    paper = run(scenario, "lqr", "paper").columns(pose)
    nonlinear = run(scenario, "lqr", "nonlinear").columns(pose)
    assert np.abs(nonlinear[:, :3] - paper[:, :3]).max() < 0.05
    assert np.abs(nonlinear[:, 3:] - paper[:, 3:]).max() < 0.02
    assert np.linalg.norm(nonlinear[-1, :3]) < 0.5 * np.linalg.norm(nonlinear[0, :3])


def test_rk4_converges_at_fourth_order():
    """Halving the step divides the error over 0.1 s by ~2⁴ (a strongly rotating, linearly damped
    bluerov2-heavy under thrust). The quadratic damping is off: |ν|ν is not smooth where a velocity changes
    sign, and there any scheme's order drops."""
    vehicle = dataclasses.replace(load_vehicle("bluerov2-heavy"), quadratic_damping=np.zeros(6))
    start = PlantState.from_eta([0, 0, DEEP_M, 0.3, -0.2, 0.5], [0.8, -0.5, 0.4, 2.0, -1.5, 2.5])
    thrust = np.array([20.0, -10.0, 5.0, 15.0, 30.0, -20.0, 10.0, 25.0])
    no_lag = dataclasses.replace(vehicle.thrusters, time_constant_s=0.0)
    vehicle = dataclasses.replace(vehicle, thrusters=no_lag)

    def final(dt_s, steps):
        plant = Plant(vehicle, start)
        for _ in range(steps):
            state = plant.step(thrust, dt_s)
        return state.x12

    exact = final(0.1 / 256, 256)
    errors = [np.abs(final(0.1 / n, n) - exact).max() for n in (4, 8)]
    assert 14 < errors[0] / errors[1] < 18


def test_specific_force_at_rest_in_still_water_and_in_a_current():
    """Upright at rest, no thrust: the IMU reads -g plus the net weight's acceleration (W - B)/M_zz; in a
    0.5 m/s current from behind it also reads the drag pushing it forward, (X_u·0.5 + X_u|u|·0.25)/M_xx."""
    vehicle = load_vehicle("bluerov2-heavy")
    M = vehicle.mass_matrix
    plant = Plant(vehicle, PlantState.from_eta(DEEP_ETA, np.zeros(6)))
    plant.step(np.zeros(8), 0.0)
    net_n = vehicle.weight_n - vehicle.buoyancy_n
    expected = [0.0, 0.0, net_n / M[2, 2] - vehicle.gravity_m_s2]
    np.testing.assert_allclose(plant.specific_force_body(), expected, atol=1e-12)
    plant.step(np.zeros(8), 0.0, Environment(current_ned_m_s=np.array([0.5, 0.0, 0.0])))
    drag_n = vehicle.linear_damping[0, 0] * 0.5 + vehicle.quadratic_damping[0] * 0.25
    assert plant.specific_force_body()[0] == pytest.approx(drag_n / M[0, 0], rel=1e-12)


@pytest.mark.parametrize("preset", PRESETS)
def test_current_wrench_is_the_mass_times_the_change_of_acceleration(preset):
    """The wrench a current adds through the relative velocity is M (ν̇ - ν̇ in still water)."""
    dyn = VehicleDynamics(load_vehicle(preset))
    rng = np.random.default_rng(8)
    for nu, current in zip(random_nu(rng, 10), rng.normal(size=(10, 3)), strict=True):
        R = rotation_from_euler(*rng.normal(size=3))
        tau = rng.normal(size=6) * 50
        expected = dyn.M @ (dyn.acceleration(nu, R, tau, current) - dyn.acceleration(nu, R, tau))
        actual = dyn.current_wrench(nu.tolist(), (R.T @ current).tolist())
        np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("coupling", ["paper-drag", "relative-velocity"])
def test_the_paper_integrators_flow_is_the_reference_exponential(coupling):
    """Plant.prepare's flow, finished with the commands, gives the reference's step: expm of the 13×13
    [[0, J, 0], [0, -M⁻¹(C + D), M⁻¹(τ - g + τ_env)], [0, 0, 0]] (docs/reference.md, the plant step)."""
    vehicle = load_vehicle("paper-auv")
    rng = np.random.default_rng(9)
    for _ in range(5):
        eta, nu = rng.normal(size=6) * [5, 5, 5, 0.3, 0.3, 1.0], rng.normal(size=6) * 0.3
        eta[2] += DEEP_M
        plant = Plant(vehicle, PlantState.from_eta(eta, nu), "paper")
        env = Environment(rng.normal(size=3) * 0.5, coupling)
        command_n = rng.normal(size=8) * 200
        plant.prepare(1.0, env)
        new = plant.finish(command_n)
        dyn, R = VehicleDynamics(vehicle), rotation_from_euler(*eta[3:])
        tau = plant.tau_thrust + plant.tau_env
        if coupling == "relative-velocity":
            tau = tau + dyn.M @ (
                dyn.acceleration(nu, R, tau, env.current_ned_m_s) - dyn.acceleration(nu, R, tau)
            )
        Z = np.zeros((13, 13))
        Z[:6, 6:12] = kinematics_matrix(eta)
        Z[6:12, 6:12] = -dyn.M_inv @ (dyn.coriolis(nu) + dyn.damping(nu))
        Z[6:12, 12] = dyn.M_inv @ (tau - dyn.restoring(R))
        expected = expm(Z) @ np.concatenate([eta, nu, [1.0]])
        np.testing.assert_allclose(new.x12, expected[:12], rtol=1e-9, atol=1e-12)
    with pytest.raises(RuntimeError, match=r"without Plant\.prepare"):
        plant.finish(command_n)


def test_exponential_integrator_matches_a_fine_rk4_over_the_paper_step():
    """paper-auv's 1 s step is stiff (yaw damping 259 1/s): the nonlinear integrator takes exponential RK4
    sub-steps there, and stays within 3e-4 m and 1e-4 m/s of RK4 with 2072 sub-steps (h·λ = 1/8), from
    states moving at 1 m/s on every axis under random thrusts of 500 N (harder than the paper run's states:
    3.7e-5 m there, docs/internals.md)."""
    vehicle = load_vehicle("paper-auv")
    dyn = VehicleDynamics(vehicle)
    body = RigidBody(dyn)
    rng = np.random.default_rng(11)
    for _ in range(3):
        eta, nu = rng.normal(size=6) * [5, 5, 5, 0.2, 0.2, 1.0], rng.normal(size=6) * [1, 1, 1, 0.1, 0.1, 0.1]
        eta[2] += DEEP_M
        start = PlantState.from_eta(eta, nu)
        command_n = rng.normal(size=8) * 500
        plant = Plant(dataclasses.replace(vehicle, thrusters=dataclasses.replace(
            vehicle.thrusters, time_constant_s=0.0)), start)  # fmt: skip
        new = plant.step(command_n, 1.0)
        x = [*start.pos_ned_m, *start.quat, *start.nu_body]
        reference = np.array(body.rk4(x, plant.tau_thrust.tolist(), None, 1 / 2072, 2072))
        np.testing.assert_allclose(new.pos_ned_m, reference[:3], atol=3e-4)
        np.testing.assert_allclose(new.quat, reference[3:7], atol=1e-5)
        np.testing.assert_allclose(new.nu_body, reference[7:], atol=1e-4)
