"""Vehicle presets: rigid body, hydrodynamics, thrusters, control tuning, sensor noise and battery, read from
the data files in `sim/model/vehicles/`.

A preset is a TOML file whose every number cites its source. `load_vehicle("paper-auv")` returns an immutable
`VehicleModel`; `with_thrust_limits` gives a copy with saturation turned on. Frames: body FRD about the body
origin CO; SI units throughout. In a preset, added_mass and linear_damping may be given by their diagonal,
thruster directions need not be unit vectors, and an ESC table (CSV beside the preset) gets its deadband made
exact (see `_with_deadband`). The whole file is read strictly (`sim.model.preset`): an unknown key, a wrong
type or a missing value is a `PresetError` naming the file and the key.
"""

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from sim.model.kinematics import skew
from sim.model.preset import PresetError, Table, choice, number, numbers, rows, string, strings
from sim.model.sensor_noise import SensorNoiseSpec

PRESET_DIR = Path(__file__).parent / "vehicles"
NEUTRAL_PWM_US = 1500.0  # ESC neutral: no thrust (ArduSub, Blue Robotics Basic ESC)


@dataclass(frozen=True)
class Thrusters:
    """The vehicle's thrusters.

    allocation : (6, n) ndarray
        τ = allocation @ thrust_n, τ = [X, Y, Z, K, M, N] in body FRD [N, N·m]; columns [d_i; r_i × d_i].
    rating_n : (n,) ndarray
        Normalisation of the actuator command on the HIL link: command = thrust_n / rating_n.
    min_thrust_n, max_thrust_n : (n,) ndarray
        Saturation limits [N] (±inf when unlimited).
    position_m : (n, 3) ndarray
        Where each thruster is, body FRD about CO [m]: one above the surface pushes nothing (`sim.plant`).
    time_constant_s : float
        First-order lag of the produced thrust (0: none).
    pwm_us, pwm_thrust_n : (k,) ndarray
        The PWM [µs] → thrust [N] table of the ESC + thruster, non-decreasing, exactly zero over the deadband
        (empty for ideal thrusters).
    deadband_us : float
        Half-width of the band around 1500 µs that produces no thrust [µs].
    """

    names: tuple[str, ...]
    allocation: np.ndarray
    rating_n: np.ndarray
    min_thrust_n: np.ndarray
    max_thrust_n: np.ndarray
    position_m: np.ndarray
    time_constant_s: float = 0.0
    pwm_us: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    pwm_thrust_n: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    deadband_us: float = 0.0

    @property
    def count(self) -> int:
        return len(self.names)

    @property
    def limited(self) -> bool:
        return bool(np.isfinite(self.min_thrust_n).any() or np.isfinite(self.max_thrust_n).any())


@dataclass(frozen=True)
class ControlTuning:
    """A preset's `[control]` table: the controllers' tuning (an absent key has its default, the reference's).

    q_diag: LQR state weights (12,); r_weight: scalar R (R·I); riccati: "continuous" (CARE, as the
    reference) or "discrete" (DARE on the ZOH model at the control step); design current d* and the
    reference's linearisation quirk (see `autopilot.control.linearize`; d* needs the preset's
    current_drag_n_per_m2_s2); position_leash_m: the largest position error the controller is shown, farther
    setpoints are approached along the line (`autopilot.modes.heading_frame`).

    `coc` (docs/coc.md): coc_boundary_layer φ of its disturbance branch [m, rad] (c and ρ are smc_c and
    smc_rho); coc_samples, the effective sample count of its residual variance estimates [steps]; coc_memory,
    the longest time constant of its disturbance estimate [steps]; coc_z_on, coc_z_full, its activation ramp
    [standard errors of the estimate]; coc_floor, the residual resolution as a fraction of each axis' full
    pilot wrench (`allocation.pilot_wrench_scale`); coc_split, False for the ablation "LQR + the
    estimate" (no split, no SMC branch). `coc-paper`: coc_window, coc_det_threshold, coc_warmup.
    """

    q_diag: tuple[float, ...] = (25.0, 100.0, 100.0, 1e4, 1e4, 1e4, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    r_weight: float = 1e-4
    riccati: Literal["continuous", "discrete"] = "continuous"
    smc_c: float = 2.5
    smc_rho: float = 0.2
    smc_boundary_layer: float = 0.0
    coc_window: int = 12
    coc_det_threshold: float = 1e-75
    coc_warmup: Literal["lqr", "zero"] = "lqr"
    coc_boundary_layer: float = 0.5
    coc_samples: float = 100.0
    coc_memory: float = 200.0
    coc_z_on: float = 2.5
    coc_z_full: float = 4.5
    coc_floor: float = 5e-4
    coc_split: bool = True
    design_current_ned_m_s: tuple[float, float, float] | None = None
    paper_power_quirk: bool = False
    position_leash_m: float = math.inf


@dataclass(frozen=True)
class BatterySpec:
    """A preset's `[battery]` table: the pack and what draws from it (`autopilot.gcs_link.battery`).

    The current is idle_current_a plus, per thruster, full_thrust_current_a · |thrust / rating|^exponent
    (exponent: current_exponent; capped at full thrust); the voltage falls linearly from full_voltage_v to
    empty_voltage_v with the charge used of capacity_mah.
    """

    capacity_mah: float
    full_voltage_v: float
    empty_voltage_v: float
    idle_current_a: float
    full_thrust_current_a: float
    current_exponent: float

    def __post_init__(self):
        if not (self.capacity_mah > 0 and self.full_voltage_v > self.empty_voltage_v >= 0):
            raise ValueError("needs capacity_mah > 0 and full_voltage_v > empty_voltage_v ≥ 0")


@dataclass(frozen=True)
class VehicleModel:
    """Fossen 6-DOF vehicle model data (Fossen 2021, eqs. 3.44, 6.3, 4.6).

    mass_rb, added_mass : (6, 6) ndarray
        Rigid-body mass matrix M_RB about CO and added mass M_A (positive-definite convention,
        M_A = -[X_u̇ …]).
    linear_damping : (6, 6) ndarray
        D_L, so the linear damping force is -D_L ν_r.
    quadratic_damping : (6,) ndarray
        Diagonal quadratic damping, force -diag(d_q |ν_r|) ν_r.
    coriolis : str
        "fossen": C(ν) from the full M_RB and M_A (Fossen eq. 6.43); "diagonal": from diag(M) only, as the
        paper's code does.
    current_drag_n_per_m2_s2 : (3,) ndarray or None
        The reference's drag of the current ½ρC_dA per body translation axis [N/(m/s)²]: its coupling
        τ_c = -κ ⊙ (Rᵀ c)² (`sim.plant`, current coupling "paper-drag") and the design-current term of the
        controllers' model (`autopilot.control.linearize`). None: the preset has none.
    control : ControlTuning
        The controllers' tuning, from the preset's [control] table.
    sensor_noise : SensorNoiseSpec
        What `--sensor-noise preset` adds to the state the autopilot receives (none: exact measurements).
    battery : BatterySpec or None
        The simulated battery the autopilot reports (None: no battery monitor).
    hull_height_m : float
        The hull's vertical extent, centred on CO [m]: where it meets the surface it loses buoyancy in
        proportion to the part above the water (`sim.model.dynamics.emerged_fraction`).
    """

    name: str
    source: str
    control_rate_hz: float
    mass_kg: float
    inertia_kg_m2: np.ndarray
    r_g_m: np.ndarray
    r_b_m: np.ndarray
    gravity_m_s2: float
    buoyancy_n: float
    hull_height_m: float
    added_mass: np.ndarray
    linear_damping: np.ndarray
    quadratic_damping: np.ndarray
    coriolis: str
    thrusters: Thrusters
    current_drag_n_per_m2_s2: np.ndarray | None = None
    control: ControlTuning = ControlTuning()
    sensor_noise: SensorNoiseSpec = dataclasses.field(default_factory=SensorNoiseSpec.none)
    battery: BatterySpec | None = None

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    @property
    def surface_depth_m(self) -> float:
        """The depth of CO with the hull's top at the surface [m]: shallower, the hull emerges."""
        return 0.5 * self.hull_height_m

    @property
    def mass_rb(self) -> np.ndarray:
        """M_RB = [[m I, -m S(r_g)], [m S(r_g), I_o]] (Fossen eq. 3.44), I_o given about CO."""
        M = np.zeros((6, 6))
        M[:3, :3] = self.mass_kg * np.eye(3)
        M[:3, 3:] = -self.mass_kg * skew(self.r_g_m)
        M[3:, :3] = self.mass_kg * skew(self.r_g_m)
        M[3:, 3:] = np.diag(self.inertia_kg_m2)
        return M

    @property
    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A."""
        return self.mass_rb + self.added_mass

    def with_mass(self, mass_kg: float) -> "VehicleModel":
        """The same vehicle with another mass, kept neutrally trimmed (B = m g): the paper's load change."""
        return dataclasses.replace(self, mass_kg=mass_kg, buoyancy_n=mass_kg * self.gravity_m_s2)

    def with_thrust_limits(self, min_thrust_n: float, max_thrust_n: float) -> "VehicleModel":
        """The same vehicle with every thruster saturated to [min_thrust_n, max_thrust_n] N."""
        n = self.thrusters.count
        thrusters = dataclasses.replace(
            self.thrusters,
            min_thrust_n=np.full(n, float(min_thrust_n)),
            max_thrust_n=np.full(n, float(max_thrust_n)),
        )
        return dataclasses.replace(self, thrusters=thrusters)


def preset_names() -> list[str]:
    """Names of the shipped vehicle presets."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def load_vehicle(name_or_path: str | Path) -> VehicleModel:
    """Load a preset by name (`paper-auv`, `bluerov2-heavy`) or from a TOML file path.

    PresetError (a ValueError), naming the file, when it is missing, unreadable or not TOML, and naming the
    key too when one is unknown, of the wrong type or missing.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = PRESET_DIR / f"{name_or_path}.toml"
        if not path.exists():
            raise PresetError(f"unknown vehicle {name_or_path!r}; presets: {', '.join(preset_names())}")
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except OSError as error:
        raise PresetError(f"vehicle {path}: {error.strerror or error}") from error
    except tomllib.TOMLDecodeError as error:
        raise PresetError(f"vehicle {path}: not TOML ({error})") from error
    return _vehicle(Table(data, path))


def _vehicle(top: Table) -> VehicleModel:
    rb, hydro = top.table("rigid_body"), top.table("hydrodynamics")
    drag = hydro.value("current_drag_n_per_m2_s2", numbers(3), None)
    vehicle = VehicleModel(
        name=top.value("name", string),
        source=top.value("source", string),
        control_rate_hz=top.value("control_rate_hz", _positive),
        mass_kg=rb.value("mass_kg", _positive),
        inertia_kg_m2=rb.value("inertia_kg_m2", numbers(3)),
        r_g_m=rb.value("r_g_m", numbers(3)),
        r_b_m=rb.value("r_b_m", numbers(3)),
        gravity_m_s2=rb.value("gravity_m_s2", _positive),
        buoyancy_n=rb.value("buoyancy_n", number),
        hull_height_m=rb.value("hull_height_m", _positive),
        added_mass=hydro.value("added_mass", _matrix_6x6),
        linear_damping=hydro.value("linear_damping", _matrix_6x6),
        quadratic_damping=hydro.value("quadratic_damping", numbers(6)),
        coriolis=hydro.value("coriolis", choice("fossen", "diagonal")),
        current_drag_n_per_m2_s2=drag,
        thrusters=_thrusters(top.table("thrusters")),
        control=_optional(top, "control", lambda t: _control(t, drag is not None), ControlTuning()),
        sensor_noise=_optional(top, "sensor_noise", _sensor_noise, SensorNoiseSpec.none()),
        battery=_optional(top, "battery", lambda t: t.dataclass(BatterySpec), None),
    )
    for table in (top, rb, hydro):
        table.done()
    return vehicle


def _control(table: Table, has_drag: bool) -> ControlTuning:
    tuning = table.dataclass(ControlTuning)
    if len(tuning.q_diag) != 12:
        raise table.error("q_diag", f"must have 12 weights, one per state, not {len(tuning.q_diag)}")
    if tuning.design_current_ned_m_s is not None and not has_drag:
        raise table.error("design_current_ned_m_s", "needs current_drag_n_per_m2_s2 in [hydrodynamics]")
    return tuning


def _optional(top: Table, key: str, read, absent):
    table = top.table(key, required=False)
    return absent if table is None else read(table)


def _positive(value) -> float:
    if number(value) <= 0:
        raise ValueError(f"must be > 0, not {value}")
    return float(value)


def _matrix_6x6(value) -> np.ndarray:
    """A 6×6 matrix given in full, or by its diagonal (6 numbers)."""
    if isinstance(value, list) and value and not isinstance(value[0], list):
        return np.diag(numbers(6)(value))
    return rows(6, 6)(value)


def _sensor_noise(table: Table) -> SensorNoiseSpec:
    values = {key: table.value(key, number) for key in table.data}
    try:
        return SensorNoiseSpec.from_table(values)
    except ValueError as error:
        raise PresetError(f"vehicle {table.path}: {error}") from None


def _with_deadband(pwm_us: np.ndarray, thrust_n: np.ndarray, deadband_us: float) -> tuple[np.ndarray, ...]:
    """The ESC table with its zero-thrust band made exact: rows inside the band replaced by zero-thrust points
    at its edges, so that linear interpolation is flat in the band and continuous at its edges."""
    outside = np.abs(pwm_us - NEUTRAL_PWM_US) > deadband_us
    edges = NEUTRAL_PWM_US + np.array([-deadband_us, deadband_us])
    pwm = np.concatenate([pwm_us[outside], edges])
    order = np.argsort(pwm)
    return pwm[order], np.concatenate([thrust_n[outside], np.zeros(2)])[order]


def _thrusters(t: Table) -> Thrusters:
    names = t.value("names", strings)
    n = len(names)
    positions = t.value("position_m", rows(3, n))
    directions = t.value("direction", rows(3, n))
    norms = np.linalg.norm(directions, axis=1, keepdims=True)
    if not norms.all():
        raise t.error("direction", "has a zero vector")
    directions /= norms
    allocation = np.vstack([directions.T, np.cross(positions, directions).T])
    pwm_us = pwm_thrust_n = np.zeros(0)
    deadband_us = t.value("deadband_us", number, 0.0)
    table_file = t.value("pwm_thrust_table", string, None)
    if table_file is not None:
        try:
            table = np.loadtxt(t.path.parent / table_file, delimiter=",", comments="#", ndmin=2)
        except (OSError, ValueError) as error:
            raise t.error("pwm_thrust_table", f"{table_file!r} unreadable ({error})") from None
        if table.shape[1] != 2:
            raise t.error("pwm_thrust_table", f"{table_file!r} must have two columns, pwm_us and thrust_n")
        pwm_us, pwm_thrust_n = table[:, 0], table[:, 1]
        if deadband_us > 0:
            pwm_us, pwm_thrust_n = _with_deadband(pwm_us, pwm_thrust_n, deadband_us)
    rating = t.value("rating_n", lambda v: numbers(n)(v) if isinstance(v, list) else np.full(n, _positive(v)))
    thrusters = Thrusters(
        names=names,
        allocation=allocation,
        rating_n=rating,
        min_thrust_n=np.full(n, t.value("min_thrust_n", number, -np.inf)),
        max_thrust_n=np.full(n, t.value("max_thrust_n", number, np.inf)),
        position_m=positions,
        time_constant_s=t.value("time_constant_s", number, 0.0),
        pwm_us=pwm_us,
        pwm_thrust_n=pwm_thrust_n,
        deadband_us=deadband_us,
    )
    t.done()
    return thrusters
