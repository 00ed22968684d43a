"""The measurements behind docs/coc.md: why the reference's switch is chaotic, and what `coc`'s parts buy.

    python benchmarks/coc_study.py [--seeds 5]      (with the project installed, e.g. .venv/bin/python)

1. The singular values of coc-paper's 12×12 window L_win (relative to the largest) at a few iterations of the
   paper experiment, its determinant, and its numerical rank: the rows all lie in the 6-dimensional row space
   of H = -2G⁻¹BᵀP, so half of the singular values are rounding noise and so is det(L_win).
2. The sensitivity of coc-paper and coc to a 1e-9 m perturbation of the start.
3. The ablation: LQR, LQR + coc's estimate without the split (COC_SPLIT 0), and coc, per vehicle × scenario,
   medians over seeds of the RMS of the true position error and log10 cost after onset (iterations n ≥ 1000),
   each vehicle with the campaign's integrator.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
import math
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from autopilot.control import ControlSettings, make_controller
from autopilot.steplog import ERROR_COLUMNS
from sim.experiment.campaign import integrator_for
from sim.experiment.run import run
from sim.plant import PlantState
from sim.scenario import paper_scenario

ONSET_ROW = 999  # iteration 1000
PROBE_ITERATIONS = (200, 1000, 1500)
CELLS = [
    ("paper-auv", kind) for kind in ("current", "increasing", "constant", "gauss-markov", "ocean-current")
] + [("bluerov2-heavy", kind) for kind in ("current", "constant", "gauss-markov")]
VARIANTS = {"lqr": ("lqr", {}), "lqr + estimate": ("coc", {"coc_split": False}), "coc": ("coc", {})}


def window_singular_values() -> None:
    scenario = paper_scenario("current", seed=1)
    r = run(scenario, "coc-paper")
    x12s = r.columns(ERROR_COLUMNS) + scenario.x_ref
    ctrl = make_controller("coc-paper", scenario.vehicle, ControlSettings.for_vehicle(scenario.vehicle))
    print("1. coc-paper's window L_win (paper-auv, current, seed 1)\n")
    print("iteration  σ_i / σ_max (i = 1 … 12)" + " " * 80 + "det(L_win)  rank")
    for n, x in enumerate(x12s, start=1):
        ctrl.step(x, scenario.x_ref)
        if n in PROBE_ITERATIONS:
            oldest = ctrl._stored % ctrl.window
            L = ctrl._L_buf[oldest : oldest + ctrl.window]
            s = np.linalg.svd(L, compute_uv=False)
            rank = int(np.sum(s > s[0] * 12 * np.finfo(float).eps))
            print(f"{n:9d}  {' '.join(f'{v:.0e}' for v in s / s[0])}  {np.linalg.det(L):.1e}  {rank}")


def cost_after_onset(r) -> float:
    return math.log10(r.column("J_step")[ONSET_ROW:].sum())


def perturbation() -> None:
    print("\n2. A 1e-9 m perturbation of the start (paper-auv, current, seed 1): change of log10 cost after "
          "onset\n")
    for name in ("coc-paper", "coc"):
        scenario = paper_scenario("current", seed=1)
        base = cost_after_onset(run(scenario, name))
        s = scenario.initial
        scenario.initial = PlantState(s.t_s, s.pos_ned_m + 1e-9, s.quat, s.nu_body)
        print(f"  {name:10s} {cost_after_onset(run(scenario, name)) - base:+.2e}")


def one_run(vehicle: str, kind: str, seed: int, variant: str) -> tuple[float, float]:
    controller, overrides = VARIANTS[variant]
    scenario = paper_scenario(kind, seed=seed, vehicle=vehicle)
    scenario.control_overrides = {**scenario.control_overrides, **overrides}
    r = run(scenario, controller, integrator_for(vehicle))
    e = r.true_x12[ONSET_ROW:, :3] - scenario.target_pose[:3]
    return math.sqrt((e**2).sum(axis=1).mean()), cost_after_onset(r)


def ablation(seeds: int) -> None:
    print(f"\n3. Ablation, medians over seeds 1 … {seeds}: RMS position error after onset [m] / log10 cost "
          "after onset\n")
    jobs = [(v, k, s, variant) for v, k in CELLS for s in range(1, seeds + 1) for variant in VARIANTS]
    with ProcessPoolExecutor() as pool:
        results = dict(zip(jobs, pool.map(one_run, *zip(*jobs, strict=True)), strict=True))
    print(f"| vehicle · scenario | {' | '.join(VARIANTS)} |")
    print("|---|" + "---:|" * len(VARIANTS))
    for v, k in CELLS:
        cells = []
        for variant in VARIANTS:
            rms, cost = zip(*(results[(v, k, s, variant)] for s in range(1, seeds + 1)), strict=True)
            cells.append(f"{statistics.median(rms):.3f} / {statistics.median(cost):.3f}")
        print(f"| {v} · {k} | {' | '.join(cells)} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    args = p.parse_args()
    window_singular_values()
    perturbation()
    ablation(args.seeds)


if __name__ == "__main__":
    main()
