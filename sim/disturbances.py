"""Current series, load schedules and thruster noise: seeded, reproducible, indexed by step.

Every current series answers `velocity_ned(n, t_s)`: the world-NED water velocity [m/s] during step n
(n = 1, 2, … as the reference's iteration index) starting at time t_s. Random series draw from their own
`numpy.random.Generator`, in step order, and remember what they drew, so any step can be asked for again.
"""

import csv
import math
from pathlib import Path

import numpy as np

UNIT_CURRENT_DIRECTION = np.ones(3) / math.sqrt(3.0)  # the reference's d* (docs/reference.md, linearisation)


class _Sequential:
    """A series generated one step after the other; drawn values are cached for repeat look-ups."""

    def __init__(self, seed: int):
        self._rng = np.random.default_rng(seed)
        self._values: list[np.ndarray] = []

    def _next(self, n: int) -> np.ndarray:
        raise NotImplementedError

    def value(self, n: int) -> np.ndarray:
        while len(self._values) < n:
            self._values.append(self._next(len(self._values) + 1))
        return self._values[n - 1]

    def velocity_ned(self, n: int, t_s: float = 0.0) -> np.ndarray:
        return self.value(n)


def _paper_sine(n: int) -> float:
    """sin(2π·5·t_n) on the reference's grid t = linspace(0, 2000, 2000): it aliases to a ~400-step period."""
    return math.sin(2 * math.pi * 5 * (n - 1) * 2000 / 1999)


class PaperCurrent(_Sequential):
    """Statistics of the stored series of the main experiment (docs/reference.md, the current):
    c_n = (1/√3)·sin(2π·5·t_n) + N(0, σ²) per axis, σ = 1.21 m/s."""

    def __init__(self, seed: int = 0, noise_std_m_s: float = 1.21):
        super().__init__(seed)
        self.noise_std_m_s = noise_std_m_s

    def _next(self, n: int) -> np.ndarray:
        return UNIT_CURRENT_DIRECTION * _paper_sine(n) + self._rng.normal(0.0, self.noise_std_m_s, 3)


class IncreasingCurrent(_Sequential):
    """The increasing current of the [INC] variant (docs/reference.md, the current): constant 0.28868 m/s
    before step 999, then a sine plus noise whose std grows as 0.004·(n-999) m/s until step 1499, then
    1.65 m/s."""

    def _next(self, n: int) -> np.ndarray:
        i = n + 1  # the reference's MATLAB column index
        if i < 1000:
            return np.full(3, 0.2886751345948129)
        std = 0.004 * (i - 1000) if i < 1500 else 1.65
        return self._rng.normal(0.0, 1.0, 3) * std + _paper_sine(n) * UNIT_CURRENT_DIRECTION


class OceanCurrent(_Sequential):
    """Supplementary S.4: U[0, 1] m/s per axis, plus a second U[0, 1] from step 1000 on."""

    def _next(self, n: int) -> np.ndarray:
        c = self._rng.uniform(0.0, 1.0, 3)
        return c + self._rng.uniform(0.0, 1.0, 3) if n >= 1000 else c


class UniformCurrent(_Sequential):
    """Supplementary S.6 (load change): 0.1·U[0, 1] m/s per axis from the first step."""

    def _next(self, n: int) -> np.ndarray:
        return 0.1 * self._rng.uniform(0.0, 1.0, 3)


class ConstantCurrent:
    """A constant water velocity in world NED [m/s]."""

    def __init__(self, velocity_ned_m_s):
        self._v = np.asarray(velocity_ned_m_s, float)

    def velocity_ned(self, n: int, t_s: float = 0.0) -> np.ndarray:
        return self._v


class GaussMarkovCurrent(_Sequential):
    """First-order Gauss–Markov current per axis (Fossen 2021 §10.3) with exact discretisation:
    x_{k+1} = μ + e^{-h/T} (x_k - μ) + σ √(1 - e^{-2h/T}) n_k, n_k ~ N(0, 1), so its stationary std is σ
    whatever the step h, and it relaxes to the mean μ, not to zero."""

    def __init__(self, mean_ned_m_s, std_m_s: float, time_constant_s: float, dt_s: float, seed: int = 0):
        super().__init__(seed)
        self.mean = np.asarray(mean_ned_m_s, float)
        self._a = math.exp(-dt_s / time_constant_s)
        self._b = std_m_s * math.sqrt(1 - self._a**2)
        self._x = self.mean.copy()

    def _next(self, n: int) -> np.ndarray:
        value = self._x
        self._x = self.mean + self._a * (self._x - self.mean) + self._b * self._rng.normal(0.0, 1.0, 3)
        return value


class RecordedCurrent:
    """A recorded series replayed from CSV, held between samples.

    The file has a header row; its first column is `iteration` (step n) or `t` (seconds), then cx, cy, cz in
    world NED m/s. Raises ValueError with the line at fault for a malformed file.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"current file {self.path} does not exist")
        with self.path.open(newline="") as f:
            rows = list(csv.reader(f))
        if not rows:
            raise ValueError(f"current file {self.path} is empty")
        header = [h.strip() for h in rows[0]]
        if len(header) != 4 or header[0] not in ("iteration", "t") or header[1:] != ["cx", "cy", "cz"]:
            expected = "'iteration,cx,cy,cz' or 't,cx,cy,cz'"
            raise ValueError(f"{self.path}:1: header must be {expected}, not {rows[0]}")
        self.by_time = header[0] == "t"
        keys, values = [], []
        for line_no, row in enumerate(rows[1:], start=2):
            if not row:
                continue
            try:
                key, *c = (float(x) for x in row)
            except ValueError:
                raise ValueError(f"{self.path}:{line_no}: not four numbers: {row}") from None
            if len(c) != 3 or not all(map(math.isfinite, [key, *c])):
                raise ValueError(f"{self.path}:{line_no}: need four finite numbers, got {row}")
            if keys and key <= keys[-1]:
                raise ValueError(f"{self.path}:{line_no}: {header[0]} must increase")
            keys.append(key)
            values.append(c)
        if not keys:
            raise ValueError(f"{self.path}: no samples")
        self._keys = np.array(keys)
        self._values = np.array(values)

    def velocity_ned(self, n: int, t_s: float = 0.0) -> np.ndarray:
        key = t_s if self.by_time else n
        i = int(np.searchsorted(self._keys, key, side="right")) - 1
        return self._values[i] if i >= 0 else np.zeros(3)


def load_change_mass_kg(n: int, initial_kg: float = 4825.0, final_kg: float = 2665.0) -> float:
    """Supplementary S.6 mass schedule: initial until step ≈667, ramp to final by ≈1333, then held."""
    start, end = 667, 1333
    if n <= start:
        return initial_kg
    if n >= end:
        return final_kg
    return initial_kg + (final_kg - initial_kg) * (n - start) / (end - start)


class ThrusterNoise(_Sequential):
    """Gaussian noise on each thruster's produced force, N(0, std²) [N], independent per step."""

    def __init__(self, count: int, std_n: float, seed: int = 0):
        super().__init__(seed)
        self.count, self.std_n = count, std_n

    def _next(self, n: int) -> np.ndarray:
        return self._rng.normal(0.0, self.std_n, self.count)
