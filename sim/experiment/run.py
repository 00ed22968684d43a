"""Run one controller through one scenario in process, recording every step.

The loop is the reference's (REFERENCE-IMPLEMENTATION S0): at iteration n = 1 … steps, record e_n, compute
τ_n, allocate it to the thrusters, and integrate the plant over dt. The per-step cost is
J_step = e_nᵀ (q_factor·Q) e_n + R ‖τ_n‖² (S9).
"""

from dataclasses import dataclass

import numpy as np

from autopilot.control import ControlSettings, make_controller, solve_gains
from autopilot.control.allocation import Allocator
from sim.dynamics import VehicleDynamics
from sim.plant import Plant
from sim.scenario import Scenario

ERROR_COLUMNS = ["e_x", "e_y", "e_z", "e_phi", "e_theta", "e_psi", "e_u", "e_v", "e_w", "e_p", "e_q", "e_r"]
TAU_COLUMNS = ["tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N"]
THRUST_COLUMNS = [f"F{i}" for i in range(1, 9)]
LEADING_COLUMNS = ["step", "t", *ERROR_COLUMNS, *TAU_COLUMNS, *THRUST_COLUMNS, "J_step"]
INTERNAL_COLUMNS = [
    *(f"xdelta_{c[2:]}" for c in ERROR_COLUMNS),
    *(f"xeps_{c[2:]}" for c in ERROR_COLUMNS),
    *(f"taudelta_{c[4:]}" for c in TAU_COLUMNS),
    *(f"taueps_{c[4:]}" for c in TAU_COLUMNS),
    "J_k",
    "det_L",
    "active",
]
COLUMNS = LEADING_COLUMNS + INTERNAL_COLUMNS


@dataclass
class Run:
    """The record of one run: `table` has one row per iteration, columns `COLUMNS`."""

    controller: str
    scenario: str
    table: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.table[:, COLUMNS.index(name)]

    def columns(self, names: list[str]) -> np.ndarray:
        return self.table[:, [COLUMNS.index(n) for n in names]]


def run(scenario: Scenario, controller: str, integrator: str = "paper", progress=None) -> Run:
    """Run `controller` through `scenario`; `progress(n)` is called after each step when given."""
    vehicle = scenario.vehicle
    settings = ControlSettings.for_vehicle(vehicle, dt_s=scenario.dt_s, **scenario.control_overrides)
    gains = solve_gains(VehicleDynamics(vehicle), settings)
    ctrl = make_controller(controller, vehicle, settings, gains)
    allocator = Allocator(vehicle.thrusters)
    plant = Plant(vehicle, scenario.initial, integrator)
    Q = gains.Q * scenario.cost_q_factor
    x_ref = scenario.x_ref
    table = np.zeros((scenario.steps, len(COLUMNS)))
    for n in range(1, scenario.steps + 1):
        state = plant.state
        out = ctrl.step(state.x12, x_ref)
        e = out.x_delta + out.x_eps
        thrust = allocator.allocate(out.tau)
        j_step = e @ Q @ e + settings.r_weight * (out.tau @ out.tau)
        table[n - 1] = [
            n, state.t_s, *e, *out.tau, *thrust, j_step,
            *out.x_delta, *out.x_eps, *out.tau_delta, *out.tau_eps, out.j_k, out.det, out.active,
        ]
        plant.step(thrust, scenario.dt_s, scenario.environment(n, state.t_s))
        if progress is not None:
            progress(n)
    return Run(controller, scenario.name, table)


def segment_sums(run: Run, segment_steps: int = 200, segments: int = 10) -> np.ndarray:
    """Raw per-segment cost sums (S9): segment s sums J_step over iterations 200(s-1)+1 … 200s-1."""
    j = run.column("J_step")
    return np.array([j[s * segment_steps : (s + 1) * segment_steps - 1].sum() for s in range(segments)])
