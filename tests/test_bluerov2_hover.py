"""bluerov2-heavy holds a hover with each controller, thruster limits and lag on, at its 50 Hz control rate.

In process: sim.plant.Plant (nonlinear RK4) + autopilot.control.make_controller + Allocator, with the
preset's own [control] tuning.
"""

import numpy as np
import pytest

from autopilot.control import make_controller
from autopilot.control.allocation import Allocator
from sim.model.vehicle import load_vehicle
from sim.plant import Environment, Plant, PlantState
from sim.wire.names import CONTROLLERS

VEHICLE = load_vehicle("bluerov2-heavy")
DEPTH_M = 10.0  # well under the surface
TARGET = np.array([0.0, 0.0, DEPTH_M, *[0.0] * 9])  # hover 10 m below the NED origin, heading north, at rest
STARTS = {
    "1 m diagonal, 10° yaw": [0.6, -0.6, DEPTH_M + 0.52915, 0.0, 0.0, np.radians(10)],
    "1 m deeper, 10° roll and pitch": [0.0, 0.0, DEPTH_M + 1.0, np.radians(10), np.radians(-10), 0.0],
}


def hover(controller: str, start_eta, seconds: float = 30.0):
    """Run the loop; returns the final state x12 and the largest thruster command [N]."""
    dt_s = 1.0 / VEHICLE.control_rate_hz
    ctrl = make_controller(controller, VEHICLE)
    allocator = Allocator(VEHICLE.thrusters)
    plant = Plant(VEHICLE, PlantState.from_eta(start_eta, np.zeros(6)))
    commands = []
    for _ in range(round(seconds / dt_s)):
        thrust = allocator.allocate(ctrl.step(plant.state.x12, TARGET).tau)
        commands.append(thrust)
        plant.step(thrust, dt_s)
    return plant.state.x12, np.array(commands)


def test_preset_is_limited_and_50_hz():
    assert VEHICLE.control_rate_hz == 50.0
    assert VEHICLE.thrusters.limited
    np.testing.assert_array_equal(VEHICLE.thrusters.min_thrust_n, -39.9)
    np.testing.assert_array_equal(VEHICLE.thrusters.max_thrust_n, 51.4)


@pytest.mark.parametrize("start", STARTS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_hover_within_5_cm_and_2_degrees_in_30_s(controller, start):
    x12, commands = hover(controller, STARTS[start])
    assert np.linalg.norm(x12[:3] - TARGET[:3]) < 0.05
    assert np.degrees(np.abs(x12[3:6])).max() < 2.0
    assert np.all(commands >= -39.9 - 1e-9) and np.all(commands <= 51.4 + 1e-9)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_holds_station_in_a_current(controller):
    """A steady 0.3 m/s current from ahead with 0.1 m/s downwards (drag 17 N; Munk pitch moment 0.37 N·m),
    starting on target. Every controller holds station (at rest, level); SMC's switching authority exceeds the
    drag, so it stays within its boundary-layer error d c / (M ρ/φ) ≈ 4 cm; LQR, with no integral action, sits
    at drag / K: 17 cm downstream and 6 cm deep."""
    dt_s = 1.0 / VEHICLE.control_rate_hz
    ctrl = make_controller(controller, VEHICLE)
    allocator = Allocator(VEHICLE.thrusters)
    plant = Plant(VEHICLE, PlantState.from_eta(TARGET[:6], np.zeros(6)))
    env = Environment(current_ned_m_s=np.array([-0.3, 0.0, 0.1]))
    for _ in range(round(30.0 / dt_s)):
        plant.step(allocator.allocate(ctrl.step(plant.state.x12, TARGET).tau), dt_s, env)
    x12 = plant.state.x12
    assert np.abs(x12[6:]).max() < 0.01
    assert np.degrees(np.abs(x12[3:6])).max() < 5.0
    assert np.linalg.norm(x12[:3] - TARGET[:3]) < (0.05 if controller == "smc" else 0.25)
