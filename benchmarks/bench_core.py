"""Benchmark of the numerical core: controller steps, plant steps and the whole paper experiment.

    python benchmarks/bench_core.py      (with the project installed, e.g. .venv/bin/python)

Every step is timed on a realistic state sequence: the states each controller meets in the paper experiment
(and, for the plant, the states and thrusts of a run), replayed in order. The machine may be shared and noisy,
so the table gives medians and p99, and ratios against a baseline measured in the same run: a bare `K @ e`
numpy matvec (6×12); the plant steps each also against a `K @ e` timed right before every step, so that ratio
sees the same moments of the load. Targets: the project's performance goals (the reference spent 62 µs per COC
step in MATLAB on an i7-13700F); bluerov2-heavy's nonlinear step ≤ 15 baselines, paper-auv's
(exponential, 1 s) < 1 ms.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import platform
import statistics
import time

import numpy as np

from autopilot.control import ControlSettings, make_controller, solve_gains
from autopilot.steplog import ERROR_COLUMNS, THRUST_COLUMNS
from sim.experiment.run import Run, run
from sim.model.dynamics import VehicleDynamics
from sim.model.vehicle import preset_names
from sim.plant import Plant, PlantState
from sim.scenario import Scenario, paper_scenario

PASSES = 3  # replays of each 1999-step sequence
EXPERIMENT_REPEATS = 3
CONTROLLERS = ("lqr", "smc", "coc-paper", "coc")
TARGET_US = {"lqr": 5.0, "smc": 25.0, "coc-paper": 60.0, "nonlinear": 40.0, "nonlinear-stiff": 1000.0}
TARGET_ROV_STEP_BASELINES = 15.0  # bluerov2-heavy's nonlinear step, in `K @ e` matvecs
COC_TARGET_X_LQR = 6.0  # coc's median step: at most this many LQR steps of the same run
COC_TARGET_P99_US = 1000.0
EXPERIMENT_TARGET_S = 10.0
ROV = "bluerov2-heavy"


def states(r: Run, scenario: Scenario) -> np.ndarray:
    """The 12-states a run went through (steps × 12)."""
    return r.columns(ERROR_COLUMNS) + scenario.x_ref


def time_controller(
    name: str, scenario: Scenario, x12s: np.ndarray, thrusts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """µs per `step` and `applied` (the thrust the run sent after it) of controller `name` over the state
    sequence, PASSES times from a fresh memory, and whether each step had COC's disturbance branch on."""
    vehicle = scenario.vehicle
    settings = ControlSettings.for_vehicle(vehicle, dt_s=scenario.dt_s)
    ctrl = make_controller(name, vehicle, settings, solve_gains(VehicleDynamics(vehicle), settings))
    x_ref, clock, times, active = scenario.x_ref, time.perf_counter_ns, [], []
    for _ in range(PASSES):
        ctrl.reset()
        for x, f in zip(x12s, thrusts, strict=True):
            t0 = clock()
            out = ctrl.step(x, x_ref)
            ctrl.applied(f)
            times.append(clock() - t0)
            active.append(out.active)
    return np.array(times) / 1e3, np.array(active)


def time_plant(
    scenario: Scenario, r: Run, integrator: str, stride: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """µs per `Plant.step` from every `stride`-th state of a run, with that step's thrust and environment, µs
    of its `finish` alone (what the SITL's sim does after the autopilot's answer), and µs of a bare `K @ e`
    timed right before each step: a baseline that sees the same moment of this shared machine's load."""
    x12s, thrusts = states(r, scenario)[::stride], r.columns(THRUST_COLUMNS)[::stride]
    plant = Plant(scenario.vehicle, scenario.initial, integrator)
    steps = zip(r.column("step").astype(int)[::stride], r.column("t")[::stride], strict=True)
    envs = [scenario.environment(n, t) for n, t in steps]
    K = np.random.default_rng(0).normal(size=(6, 12))
    clock, times = time.perf_counter_ns, []
    for _ in range(PASSES):
        for x, f, env in zip(x12s, thrusts, envs, strict=True):
            plant.state = PlantState.from_eta(x[:6], x[6:])
            t_base = clock()
            K @ x
            t0 = clock()
            plant.prepare(scenario.dt_s, env)
            t1 = clock()
            plant.finish(f)
            times.append((clock() - t0, clock() - t1, t0 - t_base))
    step_ns, finish_ns, baseline_ns = np.array(times).T
    return step_ns / 1e3, finish_ns / 1e3, baseline_ns / 1e3


def time_baseline(x12s: np.ndarray) -> np.ndarray:
    """µs per bare `K @ e` (6×12 by 12) on the same kind of vectors."""
    K = np.random.default_rng(0).normal(size=(6, 12))
    clock, times = time.perf_counter_ns, []
    for _ in range(PASSES):
        for e in x12s:
            t0 = clock()
            K @ e
            times.append(clock() - t0)
    return np.array(times) / 1e3


def experiment_wall_s() -> tuple[float, dict[str, Run], Scenario]:
    """Median wall time of the paper experiment with every controller (in process, no I/O), and the last
    runs."""
    walls = []
    for _ in range(EXPERIMENT_REPEATS):
        scenario = paper_scenario("current")
        start = time.perf_counter()
        runs = {name: run(scenario, name) for name in CONTROLLERS}
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), runs, scenario


def row(what: str, us: np.ndarray, baseline_us: float, target: float | None) -> list[str]:
    median = float(np.median(us))
    verdict = "" if target is None else ("pass" if median < target else "FAIL")
    return [
        what,
        str(len(us)),
        f"{median:.2f}",
        f"{np.percentile(us, 99):.2f}",
        f"{median / baseline_us:.1f}",
        "" if target is None else f"< {target:g} µs",
        verdict,
    ]


def print_table(rows: list[list[str]]) -> None:
    header = ["what", "steps", "median µs", "p99 µs", "× baseline", "target", "result"]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, ["-" * w for w in widths], *rows]:
        print(
            "  ".join(
                c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )


def main() -> None:
    print(
        f"tidehold core benchmark: Python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.machine()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    wall_s, runs, scenario = experiment_wall_s()
    baseline = time_baseline(states(runs["lqr"], scenario))
    base_us = float(np.median(baseline))
    rows = [row("baseline: K @ e (6×12 matvec)", baseline, base_us, None)]
    median_step_us = {}
    for name in CONTROLLERS:
        thrusts = runs[name].columns(THRUST_COLUMNS)
        us, active = time_controller(name, scenario, states(runs[name], scenario), thrusts)
        median_step_us[name] = float(np.median(us))
        if name == "coc":
            coc_p99_us = float(np.percentile(us, 99))
        rows.append(row(f"{name} step (paper-auv)", us, base_us, TARGET_US.get(name)))
        if name == "coc-paper":  # its two regimes: LQR only, or SMC plus the window's pseudo-inverse
            rows.append(row("  of which branch off", us[~active], base_us, None))
            rows.append(row("  of which branch on", us[active], base_us, None))
    plants = [("plant step, paper (paper-auv, dt 1 s)", scenario, runs["lqr"], "paper", 1, None)]
    # the 1 s step is stiff for the 259 1/s yaw damping: the exponential integrator's sub-steps
    plants.append(
        (
            "plant step, nonlinear (paper-auv, dt 1 s)",
            scenario,
            runs["lqr"],
            "nonlinear",
            1,
            "nonlinear-stiff",
        )
    )
    if ROV in preset_names():
        rov = paper_scenario("constant", vehicle=ROV)
        name = f"plant step, nonlinear ({ROV}, dt {rov.dt_s:g} s)"
        plants.append((name, rov, run(rov, "lqr", "nonlinear"), "nonlinear", 1, "nonlinear"))
    rov_baselines = None
    for name, plant_scenario, plant_run, integrator, stride, target in plants:
        step_us, finish_us, beside_us = time_plant(plant_scenario, plant_run, integrator, stride)
        rows.append(row(name, step_us, base_us, None if target is None else TARGET_US[target]))
        rows.append(row("  of which after the commands (finish)", finish_us, base_us, None))
        if plant_scenario.vehicle.name == ROV:
            rov_baselines = float(np.median(step_us)) / float(np.median(beside_us))
    print_table(rows)
    ratio = median_step_us["coc"] / median_step_us["lqr"]
    print(
        f"\ncoc step / lqr step (medians, this run): {ratio:.1f}  "
        f"(target ≤ {COC_TARGET_X_LQR:g}: {'pass' if ratio <= COC_TARGET_X_LQR else 'FAIL'}); "
        f"coc p99 {coc_p99_us:.0f} µs (target ≤ {COC_TARGET_P99_US:g}: "
        f"{'pass' if coc_p99_us <= COC_TARGET_P99_US else 'FAIL'})"
    )
    if rov_baselines is not None:
        verdict = "pass" if rov_baselines <= TARGET_ROV_STEP_BASELINES else "FAIL"
        print(
            f"\n{ROV} nonlinear plant step = {rov_baselines:.1f} × the `K @ e` timed before each step "
            f"(target ≤ {TARGET_ROV_STEP_BASELINES:g}: {verdict})"
        )
    verdict = "pass" if wall_s < EXPERIMENT_TARGET_S else "FAIL"
    print(
        f"\nwhole paper experiment ({', '.join(CONTROLLERS)}; 1999 iterations each, in process, no I/O): "
        f"median of {EXPERIMENT_REPEATS} = {wall_s:.2f} s  (target < {EXPERIMENT_TARGET_S:g} s: {verdict})"
    )


if __name__ == "__main__":
    main()
