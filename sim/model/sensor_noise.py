"""Sensor noise: what the autopilot measures of the true 12-state, step by step (seeded, deterministic).

Each component of x12 = [x, y, z, φ, θ, ψ, u, v, w, p, q, r] (world NED m, zyx Euler rad, body FRD m/s
and rad/s) is measured as truth + bias + white noise. The white noise has a standard deviation per sample;
the bias starts at zero and walks randomly, its increment over a step of dt having the standard deviation
bias_walk · √dt (bias_walk in units/√s, the random-walk density of a data sheet). A vehicle preset gives
the numbers per sensor channel in its [sensor_noise] table (see `SensorNoiseSpec.from_table`); a preset
without one measures exactly.
"""

from dataclasses import dataclass

import numpy as np

# channel: (unit of its white noise, the x12 components it covers); the bias walk is in unit/√s
CHANNELS = {
    "position": ("m", (0, 1)),  # north, east (DVL dead reckoning)
    "depth": ("m", (2,)),  # pressure sensor
    "roll_pitch": ("rad", (3, 4)),  # AHRS
    "heading": ("rad", (5,)),  # AHRS (magnetometer)
    "velocity": ("m_s", (6, 7, 8)),  # DVL, body FRD
    "rate": ("rad_s", (9, 10, 11)),  # gyro
}
STREAM = 0x5E  # the noise draws from default_rng([seed, STREAM]), so it never repeats a disturbance's numbers


@dataclass(frozen=True)
class SensorNoiseSpec:
    """White-noise standard deviations and bias random-walk densities per x12 component (12,) each, SI."""

    white_std: np.ndarray
    bias_walk: np.ndarray

    @staticmethod
    def none() -> "SensorNoiseSpec":
        return SensorNoiseSpec(np.zeros(12), np.zeros(12))

    @staticmethod
    def from_table(table: dict) -> "SensorNoiseSpec":
        """From a preset's [sensor_noise] table: `<channel>_white_<unit>` and
        `<channel>_bias_walk_<unit>_sqrt_s` for the channels of CHANNELS (absent keys are 0), e.g.
        depth_white_m, rate_bias_walk_rad_s_sqrt_s."""
        white, walk = np.zeros(12), np.zeros(12)
        known = set()
        for channel, (unit, components) in CHANNELS.items():
            white_key, walk_key = f"{channel}_white_{unit}", f"{channel}_bias_walk_{unit}_sqrt_s"
            known |= {white_key, walk_key}
            white[list(components)] = float(table.get(white_key, 0.0))
            walk[list(components)] = float(table.get(walk_key, 0.0))
        unknown = sorted(set(table) - known)
        if unknown:
            raise ValueError(
                f"unknown [sensor_noise] keys {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        if (
            (white < 0).any()
            or (walk < 0).any()
            or not (np.isfinite(white).all() and np.isfinite(walk).all())
        ):
            raise ValueError("[sensor_noise] values must be finite and ≥ 0")
        return SensorNoiseSpec(white, walk)

    @property
    def is_zero(self) -> bool:
        return not (self.white_std.any() or self.bias_walk.any())


class SensorNoise:
    """The measurement of the state, one step after the other: `measure(x12)` once per step of dt_s.

    Parameters
    ----------
    spec : SensorNoiseSpec
    dt_s : float
        The step between measurements [s] (the bias walks by bias_walk·√dt_s per step).
    seed : int
        ≥ 0; the same seed, spec and dt give the same measurements, bit for bit.
    """

    def __init__(self, spec: SensorNoiseSpec, dt_s: float, seed: int):
        self.spec = spec
        self._exact = spec.is_zero
        self._walk_step = spec.bias_walk * np.sqrt(dt_s)
        self._rng = np.random.default_rng([seed, STREAM])
        self.bias = np.zeros(12)

    def measure(self, x12: np.ndarray) -> np.ndarray:
        """The measured state (12,) of the true state x12 (12,) at this step; exactly x12 for a zero spec."""
        if self._exact:
            return x12
        draw = self._rng.standard_normal(24)
        self.bias = self.bias + self._walk_step * draw[12:]
        return x12 + self.bias + self.spec.white_std * draw[:12]
