"""The controllers: LQR, SMC, the well-posed COC (`coc`), the reference's COC (`coc-paper`), allocation,
and the factory that builds them.

Every controller has `step(x12, x_ref) -> ControlStep`, `applied(thrust_n)` (the thrust commands sent after
a step: `coc` learns from them, the others have no memory of them) and `reset()`; the state x12 = [η; ν] uses
zyx Euler angles. Settings default to the vehicle preset's `[control]` table.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from autopilot.control.allocation import pilot_wrench_scale
from autopilot.control.coc import COC
from autopilot.control.coc_paper import COCPaper
from autopilot.control.linearize import linearize
from autopilot.control.lqr import LQR, continuous_lqr, discrete_lqr
from autopilot.control.smc import SMC
from autopilot.control.step import ControlStep, tracking_error
from sim.model.dynamics import VehicleDynamics
from sim.model.vehicle import ControlTuning, VehicleModel
from sim.wire.names import CONTROLLERS

__all__ = [
    "ControlSettings",
    "ControlStep",
    "Gains",
    "make_controller",
    "solve_gains",
    "tracking_error",
]


@dataclass(frozen=True)
class ControlSettings(ControlTuning):
    """Controller tuning: a preset's `ControlTuning` (its fields are documented there) and the control step
    dt_s [s]."""

    dt_s: float = 1.0

    @staticmethod
    def for_vehicle(vehicle: VehicleModel, **overrides) -> "ControlSettings":
        """The vehicle's tuning (its preset's `[control]` table), then `overrides`; dt_s defaults to 1 / its
        control rate."""
        values = {"dt_s": 1.0 / vehicle.control_rate_hz, **overrides}
        return ControlSettings(**{**dataclasses.asdict(vehicle.control), **values})


@dataclass(frozen=True)
class Gains:
    """Linearisation about hover and the LQR solution: A (12×12), B (12×6), K (6×12), P (12×12), Q (12×12)."""

    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    P: np.ndarray
    Q: np.ndarray


def solve_gains(dyn: VehicleDynamics, settings: ControlSettings) -> Gains:
    """Linearise the nominal model about hover at rest and solve the Riccati equation of `settings`."""
    d_star = None if settings.design_current_ned_m_s is None else np.array(settings.design_current_ned_m_s)
    A, B = linearize(dyn, np.zeros(12), d_star, settings.paper_power_quirk)
    Q = np.diag(settings.q_diag)
    R = settings.r_weight * np.eye(6)
    if settings.riccati == "continuous":
        K, P = continuous_lqr(A, B, Q, R)
    elif settings.riccati == "discrete":
        K, P = discrete_lqr(A, B, Q, R, settings.dt_s)
    else:
        raise ValueError(f"riccati must be 'continuous' or 'discrete', not {settings.riccati!r}")
    return Gains(A, B, K, P, Q)


def make_controller(
    name: str, vehicle: VehicleModel, settings: ControlSettings | None = None, gains: Gains | None = None
):
    """Build controller `name` (one of CONTROLLERS) for the nominal model of `vehicle`."""
    settings = settings or ControlSettings.for_vehicle(vehicle)
    dyn = VehicleDynamics(vehicle)
    smc = SMC(dyn, settings.smc_c, settings.smc_rho, settings.smc_boundary_layer)
    if name == "smc":
        return smc
    gains = gains or solve_gains(dyn, settings)
    if name == "lqr":
        return LQR(gains.K)
    if name == "coc":
        floor = settings.coc_floor * pilot_wrench_scale(vehicle)
        return COC(
            dyn, gains.K, gains.A, gains.B, vehicle.thrusters, settings.dt_s,
            settings.smc_c, settings.smc_rho,
            settings.coc_boundary_layer, settings.coc_samples, settings.coc_memory, settings.coc_z_on,
            settings.coc_z_full, floor, settings.coc_split,
        )
    if name == "coc-paper":
        return COCPaper(
            gains.K, gains.P, gains.B, gains.Q, settings.r_weight, smc,
            settings.coc_window, settings.coc_det_threshold, settings.coc_warmup,
        )
    raise ValueError(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}")
