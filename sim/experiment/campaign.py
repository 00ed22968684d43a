"""The campaign: every vehicle × scenario × controller × seed × sensor-noise run, one row of metrics each.

`plan` lists the runs (and says which combinations do not exist), `execute` flies one run in process and
measures it (`metrics`), and `run_campaign` sends the runs not yet in DIR/runs.csv to a `concurrent.futures`
executor (local processes, or a Dask cluster's executor: the same code path) and appends each row to
runs.csv as it completes, so an interrupted campaign loses nothing and a rerun does only what is missing.

"After onset" is iterations n ≥ 1000 (the current acts from iteration 999); errors are over the true state.
"""

import contextlib
import csv
import math
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import astuple, dataclass, fields
from pathlib import Path

import numpy as np

from autopilot.steplog import THRUST_COLUMNS
from sim.experiment.run import Run, run, segment_sums
from sim.model.kinematics import wrap_angle
from sim.model.vehicle import load_vehicle
from sim.scenario import Scenario, paper_scenario

PAPER_VEHICLE = "paper-auv"
AFTER_ONSET_STEP = 1000  # the first iteration counted as "after onset"
DIVERGED_POSITION_ERROR_M = 10.0  # after onset, a true position error beyond this is a diverged run
SETTLING_BAND = 0.05  # settled: the position error within 5 % of its initial value from then on
SATURATION_TOLERANCE_N = 1e-6  # a thruster this close to a limit counts as saturated
SENSOR_NOISE_MODES = ("off", "preset")
SEGMENTS = 10
CLUSTER_CONNECT_TIMEOUT_S = 5.0


class ClusterError(Exception):
    """The Dask scheduler cannot be reached, or the 'cluster' extra is not installed."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the campaign (its key in runs.csv)."""

    vehicle: str
    scenario: str
    seed: int
    controller: str
    sensor_noise: str  # "off" | "preset"


KEY_COLUMNS = [f.name for f in fields(RunSpec)]
METRIC_COLUMNS = [
    *(f"seg{s}_log10" for s in range(1, SEGMENTS + 1)),
    "cost_log10",
    "cost_after_onset_log10",
    "rms_position_m",
    "rms_attitude_rad",
    "settling_time_s",
    "peak_abs_thrust_n",
    "mean_abs_thrust_n",
    *(f"peak_abs_{c}_n" for c in THRUST_COLUMNS),
    *(f"mean_abs_{c}_n" for c in THRUST_COLUMNS),
    "energy_n2_s",
    "saturation_fraction",
]
RUN_COLUMNS = [*KEY_COLUMNS, *METRIC_COLUMNS, "diverged", "status", "error", "wall_s", "cpu_s"]


def integrator_for(vehicle: str) -> str:
    """The experiment's integrator: the paper's exact step on paper-auv, the nonlinear plant elsewhere."""
    return "paper" if vehicle == PAPER_VEHICLE else "nonlinear"


def plan(
    vehicles: Iterable[str],
    scenarios: Iterable[str],
    controllers: Iterable[str],
    seeds: Iterable[int],
    sensor_noise: Iterable[str],
) -> tuple[list[RunSpec], list[str]]:
    """The runs in order, and one line per combination skipped because it does not exist (load-change on a
    vehicle other than paper-auv) or would repeat another (preset sensor noise on a preset without any)."""
    specs, skipped = [], []
    seeds, controllers, sensor_noise = list(seeds), list(controllers), list(sensor_noise)
    for vehicle in vehicles:
        kinds = []
        for kind in scenarios:
            try:
                paper_scenario(kind, 0, vehicle=vehicle)
                kinds.append(kind)
            except ValueError as exc:
                skipped.append(f"skipping {kind} on {vehicle}: {exc}")
        modes = sensor_noise
        if "preset" in modes and load_vehicle(vehicle).sensor_noise.is_zero:
            skipped.append(f"skipping sensor noise 'preset' on {vehicle}: its preset has none (as 'off')")
            modes = [m for m in modes if m != "preset"]
        specs += [
            RunSpec(vehicle, kind, seed, controller, noise)
            for noise in modes
            for kind in kinds
            for seed in seeds
            for controller in controllers
        ]
    return specs, skipped


def metrics(r: Run, scenario: Scenario) -> dict:
    """The row of metrics of a finished run (see METRIC_COLUMNS and docs/experiment.md)."""
    thrusters = scenario.vehicle.thrusters
    after = r.column("step") >= AFTER_ONSET_STEP
    segments = segment_sums(r, segments=SEGMENTS)
    j_step = r.column("J_step")
    position_error = np.linalg.norm(r.true_x12[:, :3] - scenario.target_pose[:3], axis=1)
    attitude_error = np.linalg.norm(wrap_angle(r.true_x12[:, 3:6] - scenario.target_pose[3:]), axis=1)
    forces = r.columns(THRUST_COLUMNS[: thrusters.count])
    saturated = (forces >= thrusters.max_thrust_n - SATURATION_TOLERANCE_N) | (
        forces <= thrusters.min_thrust_n + SATURATION_TOLERANCE_N
    )
    thrust = np.abs(forces)
    peak, mean = thrust.max(axis=0), thrust.mean(axis=0)
    row = {f"seg{s + 1}_log10": math.log10(v) for s, v in enumerate(segments)}
    row |= {
        "cost_log10": math.log10(segments.sum()),
        "cost_after_onset_log10": math.log10(j_step[after].sum()),
        "rms_position_m": float(np.sqrt(np.mean(position_error[after] ** 2))),
        "rms_attitude_rad": float(np.sqrt(np.mean(attitude_error[after] ** 2))),
        "settling_time_s": settling_time_s(position_error, scenario),
        "peak_abs_thrust_n": float(peak.max()),
        "mean_abs_thrust_n": float(thrust.mean()),
        "energy_n2_s": float((thrust**2).sum() * scenario.dt_s),
        "saturation_fraction": float(saturated.any(axis=1).mean()),
    }
    for i, name in enumerate(THRUST_COLUMNS):
        has = i < thrusters.count
        row[f"peak_abs_{name}_n"] = float(peak[i]) if has else math.nan
        row[f"mean_abs_{name}_n"] = float(mean[i]) if has else math.nan
    row["diverged"] = bool(position_error[after].max(initial=0.0) > DIVERGED_POSITION_ERROR_M)
    return row


def settling_time_s(position_error_m: np.ndarray, scenario: Scenario) -> float:
    """The first time from which the true position error stays within 5 % of its initial value until the
    current's onset (or the end, for a current from the start); NaN if it never does."""
    onset = scenario.current_onset_step
    window = position_error_m[: onset - 1] if onset > 1 else position_error_m
    outside = np.flatnonzero(window > SETTLING_BAND * position_error_m[0])
    first = 0 if outside.size == 0 else outside[-1] + 1
    return float(first * scenario.dt_s) if first < len(window) else math.nan


def execute(spec: RunSpec) -> dict:
    """Fly one run and return its runs.csv row. A diverged run is a row (diverged = True); a run that raises
    is a row with status "failed" and the error, never an exception."""
    start, start_cpu = time.perf_counter(), time.process_time()
    row = _blank_row(spec)
    try:
        scenario = paper_scenario(spec.scenario, spec.seed, vehicle=spec.vehicle)
        noise_seed = spec.seed if spec.sensor_noise == "preset" else None
        r = run(scenario, spec.controller, integrator_for(spec.vehicle), sensor_noise_seed=noise_seed)
        row |= metrics(r, scenario)
    except FloatingPointError as exc:  # the state stopped being finite: diverged, measured no further
        row |= {"diverged": True, "error": str(exc)}
    except Exception as exc:  # any failure of one run is recorded, and the campaign goes on
        row = failed_row(spec, exc)
    row["wall_s"], row["cpu_s"] = time.perf_counter() - start, time.process_time() - start_cpu
    return row


def _blank_row(spec: RunSpec) -> dict:
    row = dict(zip(KEY_COLUMNS, astuple(spec), strict=True)) | dict.fromkeys(METRIC_COLUMNS, math.nan)
    return row | {"diverged": False, "status": "ok", "error": "", "wall_s": math.nan, "cpu_s": math.nan}


def failed_row(spec: RunSpec, exc: BaseException) -> dict:
    """The runs.csv row of a run that raised `exc` (in the run, or on its way to or from a worker)."""
    return _blank_row(spec) | {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}


class RunsFile:
    """DIR/runs.csv, appended one flushed row at a time; `done` holds the keys of the rows already there.

    A last line cut short by an interruption is dropped on opening. A file with another header is refused
    (ValueError) rather than mixed with.
    """

    def __init__(self, path: Path):
        self.path = path
        self.done: set[tuple] = set()
        if path.exists() and path.stat().st_size:
            text = path.read_text(encoding="utf-8")
            if not text.endswith("\n"):
                text = text[: text.rfind("\n") + 1]
                path.write_text(text, encoding="utf-8")
            rows = list(csv.reader(text.splitlines()))
            if rows and rows[0] != RUN_COLUMNS:
                raise ValueError(f"{path} has other columns than this version's runs.csv; use another --out")
            self.done = {spec_of(dict(zip(RUN_COLUMNS, r, strict=True))) for r in rows[1:] if r}
        new = not (path.exists() and path.stat().st_size)
        self._file = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._file, RUN_COLUMNS)
        if new:
            self._writer.writeheader()
            self._file.flush()

    def append(self, row: dict) -> None:
        self._writer.writerow({k: repr(float(v)) if isinstance(v, float) else v for k, v in row.items()})
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def spec_of(row: dict) -> RunSpec:
    """The RunSpec of a runs.csv row (values as read: strings)."""
    return RunSpec(row["vehicle"], row["scenario"], int(row["seed"]), row["controller"], row["sensor_noise"])


def read_runs(path: Path) -> list[dict]:
    """The rows of runs.csv with numbers as floats and `diverged` as bool."""
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        row["seed"] = int(row["seed"])
        row["diverged"] = row["diverged"] == "True"
        for name in [*METRIC_COLUMNS, "wall_s", "cpu_s"]:
            row[name] = float(row[name])
    return rows


def run_campaign(
    specs: list[RunSpec],
    runs_file: RunsFile,
    executor: Executor,
    on_row: Callable[[dict], None] = lambda row: None,
    execute_run: Callable[[RunSpec], dict] = execute,
) -> int:
    """Run every spec not yet in `runs_file` on `executor`, appending each row as it completes; `on_row(row)`
    after each. Returns the number of runs done now."""
    todo = [s for s in specs if s not in runs_file.done]
    futures = {executor.submit(execute_run, s): s for s in todo}
    try:
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as exc:  # the run never came back (a worker lost, a task that did not pickle)
                row = failed_row(futures[future], exc)
            runs_file.append(row)
            runs_file.done.add(spec_of(row))
            on_row(row)
    finally:
        for future in futures:
            future.cancel()
    return len(todo)


@contextlib.contextmanager
def executor_for(jobs: int, cluster: str | None = None) -> Iterator[Executor]:
    """A `concurrent.futures` executor: `jobs` local processes, or, given a scheduler address
    (tcp://HOST:8786), the executor of a Dask distributed client connected to it (ClusterError if it cannot
    be reached)."""
    if cluster is None:
        with ProcessPoolExecutor(jobs) as pool:
            yield pool
        return
    try:
        from distributed import Client
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:
        raise ClusterError("--cluster needs Dask: install the 'cluster' extra (dask[distributed])") from None
    try:  # before the client: one that fails on a malformed address leaves a traceback at exit
        parse_host_port(parse_address(cluster)[1])
    except ValueError as exc:
        message = f"--cluster {cluster!r} is not a scheduler address (tcp://HOST:PORT): {exc}"
        raise ClusterError(message) from None
    try:
        client = Client(cluster, timeout=CLUSTER_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {cluster}: {exc}") from None
    # pure=False: every submitted run is flown, never served from the results of an equal earlier task
    with client, client.get_executor(pure=False) as executor:
        yield executor
