"""Scenarios: a vehicle, where it starts, where it should hover, and what disturbs it, step by step.

`paper_scenario(kind)` builds the paper's hover experiment (docs/reference.md: the scenario, the current):
1999 iterations of 1 s from x₀ = [45, 45, 110, 0, 0, 0 | 1, 1, 1, 0, 0, 0] to the target
[50, 50, 100, 0, 0, 0].
`hover_scenario(vehicle, kind)` is the SITL's default for other vehicles: hold 10 m depth from 1 m away.
`Scenario.environment(n, t_s)` tells the plant what acts during step n.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim import disturbances as dist
from sim.model.vehicle import VehicleModel, load_vehicle
from sim.plant import Environment, PlantState

PAPER_KINDS = (
    "current",
    "increasing",
    "load-change",
    "ocean-current",
    "constant",
    "gauss-markov",
    "gauss-markov-strong",
)
PAPER_X0 = np.array([45.0, 45.0, 110.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
PAPER_TARGET = np.array([50.0, 50.0, 100.0, 0.0, 0.0, 0.0])
PAPER_CURRENT_ONSET_STEP = 999  # the drag acts for MATLAB index i > 999 (docs/reference.md, the current)
GAUSS_MARKOV_STD_M_S = {"gauss-markov": 0.3, "gauss-markov-strong": 0.5}  # the current's σ about its mean
HOVER_KINDS = ("hover", "hover-current", "hover-gauss-markov")
HOVER_TARGET = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])  # 10 m deep, heading north [m, rad]
HOVER_START_OFFSET_M = np.array([0.0, 1.0, 1.0])  # start 1 m east of and 1 m below the target
HOVER_CURRENT_NED_M_S = np.array([0.2, 0.1, 0.0])


@dataclass
class Scenario:
    """Everything but the controller: vehicle, timing, start, target and disturbances.

    current : any object with `velocity_ned(n, t_s)` (see `sim.disturbances`), or None
    current_onset_step : steps before this one see no current
    control_overrides : `ControlSettings` fields this scenario changes (the paper's variants retune R, ε, …)
    cost_q_factor : the factor on Q in the reported cost (supplementary S.4-S.6 weight it differently)
    """

    name: str
    vehicle: VehicleModel
    dt_s: float
    steps: int
    initial: PlantState
    target_pose: np.ndarray  # [x, y, z] NED m, [φ, θ, ψ] rad
    current: object | None = None
    current_coupling: str = "relative-velocity"
    current_onset_step: int = 1
    mass_schedule: object | None = None  # callable n -> kg
    thrust_noise: dist.ThrusterNoise | None = None
    control_overrides: dict = field(default_factory=dict)
    cost_q_factor: np.ndarray | float = 1.0

    @property
    def x_ref(self) -> np.ndarray:
        return np.concatenate([self.target_pose, np.zeros(6)])

    def environment(self, n: int, t_s: float) -> Environment:
        current = np.zeros(3)
        if self.current is not None and n >= self.current_onset_step:
            current = np.asarray(self.current.velocity_ned(n, t_s), float)
        return Environment(
            current_ned_m_s=current,
            coupling=self.current_coupling,
            mass_kg=None if self.mass_schedule is None else self.mass_schedule(n),
            thrust_noise_n=None if self.thrust_noise is None else self.thrust_noise.value(n),
        )


def paper_scenario(
    kind: str = "current",
    seed: int = 0,
    current_file: str | Path | None = None,
    vehicle: VehicleModel | str = "paper-auv",
    thrust_noise_std_n: float = 0.0,
) -> Scenario:
    """The paper's hover experiment with the disturbance `kind` (one of PAPER_KINDS).

    The experiment keeps the paper's 1999 iterations (current from iteration 999, ten 200-iteration cost
    segments) on any vehicle; an iteration is one control step, 1 / `vehicle.control_rate_hz` (1 s for
    paper-auv, 0.02 s, so 40 s in all, for a 50 Hz ROV). The current acts through the code's sign-less drag
    on a preset with the code's drag coefficients (paper-auv's current_drag_n_per_m2_s2, its hull's), and
    through the relative velocity (Fossen) on others; ocean-current's design current (the controllers' model
    of the current) needs those coefficients too, so only such a preset has one.

    current: the main experiment's current (generated with the statistics of the stored series, or replayed
    from `current_file`), on from step 999; increasing: the [INC] variant (R = 1e-3, zero-thrust warm-up);
    ocean-current: supplementary S.4; load-change: S.6 (mass ramp 4825 → 2665 kg, small uniform current from
    the first step); constant: 0.5 m/s along [1, 1, 1]/√3 from step 999; gauss-markov: a Gauss–Markov
    current about that mean (σ 0.3 m/s, T 100 s) from step 999; gauss-markov-strong: the same with σ 0.5 m/s,
    which holds bluerov2-heavy's thrusters at their limits for a fifth of the run (median over seeds) and
    is still within what they can hold (0.8 m/s swept LQR away in 4 of 20 seeds, coc in 2): a saturating case.
    """
    if kind not in PAPER_KINDS:
        raise ValueError(f"unknown scenario {kind!r}; choose from {', '.join(PAPER_KINDS)}")
    vehicle = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    is_paper_auv = vehicle.name == "paper-auv"
    has_paper_drag = vehicle.current_drag_n_per_m2_s2 is not None
    if kind == "load-change" and not is_paper_auv:
        raise ValueError("scenario 'load-change' is paper-auv's mass schedule (4825 → 2665 kg); not for "
                         f"{vehicle.name}")
    dt_s = 1.0 / vehicle.control_rate_hz
    onset = PAPER_CURRENT_ONSET_STEP
    mass_schedule = None
    overrides: dict = {}
    q_factor: float = 1.0
    variant_r = {"r_weight": 1e-3, "coc_warmup": "zero"}
    if kind == "current":
        current = dist.PaperCurrent(seed)
    elif kind == "increasing":
        current, overrides = dist.IncreasingCurrent(seed), variant_r
    elif kind == "ocean-current":
        current = dist.OceanCurrent(seed)
        overrides = {**variant_r, "coc_det_threshold": 1e-80}
        if has_paper_drag:  # the design current's term is κ y², κ the preset's drag coefficients
            overrides["design_current_ned_m_s"] = tuple(0.5 * dist.UNIT_CURRENT_DIRECTION)
        q_factor = 1000.0
    elif kind == "load-change":
        current, onset, mass_schedule = dist.UniformCurrent(seed), 1, dist.load_change_mass_kg
        overrides, q_factor = variant_r, 200.0
    elif kind == "constant":
        current = dist.ConstantCurrent(0.5 * dist.UNIT_CURRENT_DIRECTION)
    else:
        std = GAUSS_MARKOV_STD_M_S[kind]
        current = dist.GaussMarkovCurrent(0.5 * dist.UNIT_CURRENT_DIRECTION, std, 100.0, dt_s, seed)
    if current_file is not None:
        current = dist.RecordedCurrent(current_file)
    count = vehicle.thrusters.count
    noise = dist.ThrusterNoise(count, thrust_noise_std_n, seed + 1) if thrust_noise_std_n else None
    return Scenario(
        name=f"paper-{kind}",
        vehicle=vehicle,
        dt_s=dt_s,
        steps=1999,
        initial=PlantState.from_eta(PAPER_X0[:6], PAPER_X0[6:]),
        target_pose=PAPER_TARGET.copy(),
        current=current,
        current_coupling="paper-drag" if has_paper_drag else "relative-velocity",
        current_onset_step=onset,
        mass_schedule=mass_schedule,
        thrust_noise=noise,
        control_overrides=overrides,
        cost_q_factor=q_factor,
    )


def hover_scenario(vehicle="bluerov2-heavy", kind: str = "hover-current", seed: int = 0,
                   duration_s: float = 60.0) -> Scenario:
    """Hover at 10 m depth from a start 1 m east of and 1 m below the target, for duration_s at the vehicle's
    control rate. hover: still water; hover-current: a steady current of [0.2, 0.1, 0] m/s NED;
    hover-gauss-markov: a Gauss–Markov current about that mean (σ 0.05 m/s, T 20 s)."""
    if kind not in HOVER_KINDS:
        raise ValueError(f"unknown hover scenario {kind!r}; choose from {', '.join(HOVER_KINDS)}")
    vehicle = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    dt_s = 1.0 / vehicle.control_rate_hz
    current = {
        "hover": None,
        "hover-current": dist.ConstantCurrent(HOVER_CURRENT_NED_M_S),
        "hover-gauss-markov": dist.GaussMarkovCurrent(HOVER_CURRENT_NED_M_S, 0.05, 20.0, dt_s, seed),
    }[kind]
    start = HOVER_TARGET.copy()
    start[:3] += HOVER_START_OFFSET_M
    return Scenario(
        name=kind, vehicle=vehicle, dt_s=dt_s, steps=round(duration_s / dt_s),
        initial=PlantState.from_eta(start, np.zeros(6)), target_pose=HOVER_TARGET.copy(), current=current,
    )
