"""Run one controller through one scenario in process, recording every step.

The loop is the reference's (docs/reference.md, the loop): at iteration n = 1 … steps, record e_n, compute
τ_n, allocate it to the thrusters, and integrate the plant over dt. The control side is the autopilot's own
`AutopilotCore`, armed in GUIDED at the scenario's target, so an experiment runs exactly the code the SITL
runs. The per-step cost is J_step = e_nᵀ (q_factor·Q) e_n + R ‖τ_n‖² (docs/reference.md, the cost), over
the error the controller sees. With sensor noise the controller sees a measured state
(`sim.model.sensor_noise`); the true state of every step is kept beside the table, in `Run.true_x12`.
"""

from dataclasses import dataclass

import numpy as np

from autopilot.control import ControlSettings
from autopilot.core import AutopilotCore, Target
from autopilot.steplog import COLUMNS, ERROR_COLUMNS, step_row
from sim.model.sensor_noise import SensorNoise
from sim.plant import Plant
from sim.scenario import Scenario
from sim.wire.names import Mode

__all__ = ["COLUMNS", "ERROR_COLUMNS", "Run", "run", "segment_sums"]


@dataclass
class Run:
    """The record of one run: `table` has one row per iteration, columns `COLUMNS`; `true_x12` the true state
    at the start of each iteration (steps, 12), which the controller saw only through the sensors."""

    controller: str
    scenario: str
    table: np.ndarray
    true_x12: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.table[:, COLUMNS.index(name)]

    def columns(self, names: list[str]) -> np.ndarray:
        return self.table[:, [COLUMNS.index(n) for n in names]]


def run(
    scenario: Scenario,
    controller: str,
    integrator: str = "paper",
    progress=None,
    sensor_noise_seed: int | None = None,
) -> Run:
    """Run `controller` through `scenario`; `progress(n)` is called after each step when given.

    sensor_noise_seed: None, the controller sees the true state; an int ≥ 0, it sees the state through the
    vehicle preset's sensor noise, seeded with it.

    Raises FloatingPointError when the state stops being finite (the closed loop diverged).
    """
    vehicle = scenario.vehicle
    settings = ControlSettings.for_vehicle(vehicle, dt_s=scenario.dt_s, **scenario.control_overrides)
    core = AutopilotCore(vehicle, controller, settings)
    plant = Plant(vehicle, scenario.initial, integrator)
    sensors = None
    if sensor_noise_seed is not None:
        sensors = SensorNoise(vehicle.sensor_noise, scenario.dt_s, sensor_noise_seed)
    core.control_step(0, plant.state.x12)  # the first state frame, disarmed: the pre-arm checks need one
    for request in (core.set_mode(Mode.GUIDED), core.arm(),
                    core.set_target(Target(scenario.target_pose[:3], scenario.target_pose[5]))):
        if not request.ok:
            raise RuntimeError(f"the autopilot refused to start the run: {request.reason}")
    q_weights = np.array(settings.q_diag) * scenario.cost_q_factor
    table = np.zeros((scenario.steps, len(COLUMNS)))
    true_x12 = np.zeros((scenario.steps, 12))
    for n in range(1, scenario.steps + 1):
        state = plant.state
        x12 = state.x12
        if not np.isfinite(x12).all():
            raise FloatingPointError(f"{controller} diverged: the state is not finite at iteration {n}")
        true_x12[n - 1] = x12
        if sensors is not None:
            x12 = sensors.measure(x12)
        thrust = core.control_step(round(state.t_s * 1e6), x12)
        table[n - 1] = step_row(n, state.t_s, core.last_step, thrust, q_weights, settings.r_weight)
        plant.step(thrust, scenario.dt_s, scenario.environment(n, state.t_s))
        if progress is not None:
            progress(n)
    return Run(controller, scenario.name, table, true_x12)


def segment_sums(
    run: Run, segment_steps: int = 200, segments: int = 10, column: str = "J_step"
) -> np.ndarray:
    """Per-segment sums of `column` (docs/reference.md, the cost): segment s sums iterations
    200(s-1)+1 … 200s-1.

    The J_step sums are the raw Fig. 6 costs; over "active" they count COC's steps with its switch on.
    """
    values = run.column(column)
    return np.array([values[s * segment_steps : (s + 1) * segment_steps - 1].sum() for s in range(segments)])
