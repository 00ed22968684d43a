"""Vehicle presets: rigid body, hydrodynamics and thrusters, read from the data files in
`sim/model/vehicles/`.

A preset is a TOML file whose every number cites its source. `load_vehicle("paper-auv")` returns an immutable
`Vehicle`; `with_thrust_limits` gives a copy with saturation turned on. Frames: body FRD about the body
origin CO; SI units throughout. In a preset, added_mass and linear_damping may be given by their diagonal,
thruster directions need not be unit vectors, and an ESC table (CSV beside the preset) gets its deadband made
exact (see `_with_deadband`).
"""

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.model.kinematics import skew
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
class Vehicle:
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
    sensor_noise : SensorNoiseSpec
        What `--sensor-noise preset` adds to the state the autopilot receives (none: exact measurements).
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
    added_mass: np.ndarray
    linear_damping: np.ndarray
    quadratic_damping: np.ndarray
    coriolis: str
    thrusters: Thrusters
    sensor_noise: SensorNoiseSpec = dataclasses.field(default_factory=SensorNoiseSpec.none)

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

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

    def with_mass(self, mass_kg: float) -> "Vehicle":
        """The same vehicle with another mass, kept neutrally trimmed (B = m g): the paper's load change."""
        return dataclasses.replace(self, mass_kg=mass_kg, buoyancy_n=mass_kg * self.gravity_m_s2)

    def with_thrust_limits(self, min_thrust_n: float, max_thrust_n: float) -> "Vehicle":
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


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load a preset by name (`paper-auv`, `bluerov2-heavy`) or from a TOML file path.

    ValueError, naming the file, when it is missing, unreadable, not TOML or lacks a field.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = PRESET_DIR / f"{name_or_path}.toml"
        if not path.exists():
            raise ValueError(f"unknown vehicle {name_or_path!r}; presets: {', '.join(preset_names())}")
    try:
        with path.open("rb") as f:
            return _vehicle(tomllib.load(f), path)
    except OSError as error:
        raise ValueError(f"vehicle {path}: {error.strerror or error}") from error
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"vehicle {path}: not TOML ({error})") from error
    except KeyError as error:
        raise ValueError(f"vehicle {path}: missing {error.args[0]!r}") from error
    except (TypeError, ValueError, IndexError) as error:
        raise ValueError(f"vehicle {path}: malformed ({error})") from error


def _vehicle(data: dict, path: Path) -> Vehicle:
    rb, hydro = data["rigid_body"], data["hydrodynamics"]
    return Vehicle(
        name=data["name"],
        source=data["source"],
        control_rate_hz=float(data["control_rate_hz"]),
        mass_kg=float(rb["mass_kg"]),
        inertia_kg_m2=np.array(rb["inertia_kg_m2"], float),
        r_g_m=np.array(rb["r_g_m"], float),
        r_b_m=np.array(rb["r_b_m"], float),
        gravity_m_s2=float(rb["gravity_m_s2"]),
        buoyancy_n=float(rb["buoyancy_n"]),
        added_mass=_matrix_6x6(hydro["added_mass"]),
        linear_damping=_matrix_6x6(hydro["linear_damping"]),
        quadratic_damping=np.array(hydro["quadratic_damping"], float),
        coriolis=hydro["coriolis"],
        thrusters=_load_thrusters(data["thrusters"], path.parent),
        sensor_noise=SensorNoiseSpec.from_table(data.get("sensor_noise", {})),
    )


def _matrix_6x6(value: list) -> np.ndarray:
    """A 6×6 matrix given in full, or by its diagonal (6 numbers)."""
    m = np.array(value, float)
    return np.diag(m) if m.shape == (6,) else m


def _with_deadband(pwm_us: np.ndarray, thrust_n: np.ndarray, deadband_us: float) -> tuple[np.ndarray, ...]:
    """The ESC table with its zero-thrust band made exact: rows inside the band replaced by zero-thrust points
    at its edges, so that linear interpolation is flat in the band and continuous at its edges."""
    outside = np.abs(pwm_us - NEUTRAL_PWM_US) > deadband_us
    edges = NEUTRAL_PWM_US + np.array([-deadband_us, deadband_us])
    pwm = np.concatenate([pwm_us[outside], edges])
    order = np.argsort(pwm)
    return pwm[order], np.concatenate([thrust_n[outside], np.zeros(2)])[order]


def _load_thrusters(t: dict, folder: Path) -> Thrusters:
    positions = np.array(t["position_m"], float)
    directions = np.array(t["direction"], float)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    n = len(positions)
    allocation = np.vstack([directions.T, np.cross(positions, directions).T])
    pwm_us = pwm_thrust_n = np.zeros(0)
    deadband_us = float(t.get("deadband_us", 0.0))
    if "pwm_thrust_table" in t:
        table = np.loadtxt(folder / t["pwm_thrust_table"], delimiter=",", comments="#")
        pwm_us, pwm_thrust_n = table[:, 0], table[:, 1]
        if deadband_us > 0:
            pwm_us, pwm_thrust_n = _with_deadband(pwm_us, pwm_thrust_n, deadband_us)

    def limit(key: str, default: float) -> np.ndarray:
        return np.full(n, float(t[key])) if key in t else np.full(n, default)

    return Thrusters(
        names=tuple(t["names"]),
        allocation=allocation,
        rating_n=np.broadcast_to(np.array(t["rating_n"], float), (n,)).copy(),
        min_thrust_n=limit("min_thrust_n", -np.inf),
        max_thrust_n=limit("max_thrust_n", np.inf),
        time_constant_s=float(t.get("time_constant_s", 0.0)),
        pwm_us=pwm_us,
        pwm_thrust_n=pwm_thrust_n,
        deadband_us=deadband_us,
    )
