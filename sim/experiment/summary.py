"""DIR/summary.md of a campaign: medians and IQRs per cell and controller, the targets table, box plots.

A cell is vehicle × scenario × sensor noise; its runs differ by controller and seed. The targets are the
campaign targets that runs.csv can tell, checked for `coc` against `lqr` and `smc` (docs/experiment.md).
"""

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sim.experiment.report import _table
from sim.wire.names import CONTROLLERS

CANDIDATE = "coc"
# Cells where the disturbance can be compensated (target 1: ≤ 0.5 × LQR's error; target 3: ≤ LQR's − 0.1)
COMPENSABLE = {
    ("paper-auv", "current"),
    ("paper-auv", "increasing"),
    ("bluerov2-heavy", "constant"),
    ("bluerov2-heavy", "gauss-markov"),
}
# What the per-cell tables show: column, header, format
SHOWN = [
    ("cost_log10", "log10 cost", "{:.3f}"),
    ("cost_after_onset_log10", "log10 cost after onset", "{:.3f}"),
    ("rms_position_m", "RMS position [m]", "{:.3g}"),
    ("rms_attitude_rad", "RMS attitude [rad]", "{:.3g}"),
    ("settling_time_s", "settling 5 % [s]", "{:.3g}"),
    ("mean_abs_thrust_n", "mean abs F [N]", "{:.3g}"),
    ("energy_n2_s", "energy [N² s]", "{:.3g}"),
    ("saturation_fraction", "saturated", "{:.2f}"),
]
BOXED = ["cost_after_onset_log10", "rms_position_m", "mean_abs_thrust_n", "energy_n2_s"]
TARGETS = [
    "1 accuracy",
    "2 cheaper than SMC",
    "3 cost after onset",
    "4 no divergence",
    "5 seed IQR",
    "6 segments 1-5",
]


def _median(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.median(values)) if values else math.nan


def _iqr(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.subtract(*np.percentile(values, [75, 25]))) if values else math.nan


def cells(rows: list[dict]) -> dict[tuple, dict[str, list[dict]]]:
    """(vehicle, scenario, sensor_noise) → controller → its rows, sorted (controllers as in CONTROLLERS)."""
    rank = {name: i for i, name in enumerate(CONTROLLERS)}

    def order(r: dict) -> tuple:
        controller = (rank.get(r["controller"], len(rank)), r["controller"])
        return r["vehicle"], r["scenario"], r["sensor_noise"], controller, r["seed"]

    grouped: dict[tuple, dict[str, list[dict]]] = {}
    for row in sorted(rows, key=order):
        cell = grouped.setdefault((row["vehicle"], row["scenario"], row["sensor_noise"]), {})
        cell.setdefault(row["controller"], []).append(row)
    return grouped


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["status"] == "ok"]


def _stat(rows: list[dict], column: str, of: Callable = _median) -> float:
    return of([r[column] for r in _ok(rows)])


def _verdict(passed: bool, text: str) -> str:
    return f"{'pass' if passed else '**fail**'} ({text})"


def targets(cell: tuple, by_controller: dict[str, list[dict]], candidate: str = CANDIDATE) -> list[str]:
    """The verdict of each of TARGETS for `candidate` in one cell: "pass (…)", "**fail** (…)" or "n/a (…)"."""
    coc, lqr, smc = (by_controller.get(c) for c in (candidate, "lqr", "smc"))
    compensable = cell[:2] in COMPENSABLE
    if not coc:
        return [f"n/a (no {candidate} runs)"] * len(TARGETS)

    def against(other, name: str, check: Callable[[], str]) -> str:
        if not _ok(coc):
            return f"n/a (no {candidate} run finished)"
        return check() if other and _ok(other) else f"n/a (no {name} runs)"

    def accuracy() -> str:
        factor = 0.5 if compensable else 1.0
        ratio = _stat(coc, "rms_position_m") / _stat(lqr, "rms_position_m")
        return _verdict(ratio <= factor, f"{ratio:.2f} × LQR's, target ≤ {factor}")

    def cheaper() -> str:
        cost = _stat(coc, "cost_log10") - _stat(smc, "cost_log10")
        thrust = _stat(coc, "mean_abs_thrust_n") / _stat(smc, "mean_abs_thrust_n")
        energy = _stat(coc, "energy_n2_s") / _stat(smc, "energy_n2_s")
        return _verdict(
            cost < 0 and thrust <= 0.9 and energy <= 0.9,
            f"log10 cost {cost:+.3f}, mean abs F {thrust:.2f} ×, energy {energy:.2f} × SMC's",
        )

    def after_onset() -> str:
        margin = 0.1 if compensable else 0.0
        difference = _stat(coc, "cost_after_onset_log10") - _stat(lqr, "cost_after_onset_log10")
        return _verdict(difference <= -margin, f"{difference:+.3f} vs LQR's, target ≤ {-margin:+.1f}")

    def no_divergence() -> str:
        diverged = sum(r["diverged"] for r in coc)
        failed = len(coc) - len(_ok(coc))
        return _verdict(diverged == 0 and failed == 0, f"{diverged} diverged, {failed} failed of {len(coc)}")

    def seed_iqr() -> str:
        ours = _stat(coc, "cost_after_onset_log10", _iqr)
        bound = 1.25 * _stat(lqr, "cost_after_onset_log10", _iqr) + 0.02
        return _verdict(ours <= bound, f"IQR {ours:.3f}, target ≤ {bound:.3f}")

    def before_onset() -> str:
        worst = max(abs(_stat(coc, f"seg{s}_log10") - _stat(lqr, f"seg{s}_log10")) for s in range(1, 6))
        return _verdict(worst <= 0.01, f"max |Δ log10| {worst:.4f}, target ≤ 0.01")

    return [
        against(lqr, "lqr", accuracy),
        against(smc, "smc", cheaper),
        against(lqr, "lqr", after_onset),
        no_divergence(),
        against(lqr, "lqr", seed_iqr),
        against(lqr, "lqr", before_onset),
    ]


def _cell_name(cell: tuple) -> str:
    vehicle, scenario, noise = cell
    return f"{vehicle} × {scenario}, sensor noise {noise}"


def _cell_file(cell: tuple) -> str:
    return "box_{}_{}_{}.png".format(*cell)


def build_summary(rows: list[dict], figures: list[str], note: str = "") -> str:
    """summary.md of the rows of runs.csv (as `campaign.read_runs` gives them)."""
    grouped = cells(rows)
    failed = [r for r in rows if r["status"] != "ok"]
    lines = [
        "# Campaign summary",
        "",
        f"{len(rows)} runs in {len(grouped)} cells; {sum(r['diverged'] for r in rows)} diverged, "
        f"{len(failed)} failed. Medians over the seeds, [interquartile range] beside them; errors are RMS "
        "after onset (iterations n ≥ 1000) over the true state; costs over the error the controller saw.",
        "",
        "## Targets",
        "",
        f"`{CANDIDATE}` against `lqr` and `smc` in each cell: the targets 1-4, 5's seed IQR and 6's segments "
        "1-5 (docs/experiment.md says what each asks).",
        "",
        *_table(["cell", *TARGETS], [[_cell_name(c), *targets(c, b)] for c, b in grouped.items()]),
        "",
    ]
    for cell, by_controller in grouped.items():
        lines += [f"## {_cell_name(cell)}", ""]
        table = []
        for controller, runs in by_controller.items():
            stats = [
                f"{fmt.format(_stat(runs, col))} [{fmt.format(_stat(runs, col, _iqr))}]"
                for col, _, fmt in SHOWN
            ]
            diverged = sum(r["diverged"] for r in runs)
            table.append([controller, len(runs), diverged, len(runs) - len(_ok(runs)), *stats])
        lines += _table(["controller", "runs", "diverged", "failed", *(h for _, h, _ in SHOWN)], table)
        if _cell_file(cell) in figures:
            lines += ["", f"![{_cell_name(cell)}]({_cell_file(cell)})"]
        lines.append("")
    if failed:
        lines += ["## Failed runs", ""]
        lines += _table(
            ["vehicle", "scenario", "seed", "controller", "sensor noise", "error"],
            [
                [r["vehicle"], r["scenario"], r["seed"], r["controller"], r["sensor_noise"], r["error"]]
                for r in failed
            ],
        )
        lines.append("")
    if note:
        lines += [note, ""]
    return "\n".join(lines)


def write_box_plots(out_dir: Path, rows: list[dict]) -> list[str]:
    """One PNG per cell: box plots over the seeds of BOXED, one box per controller. Returns the file names."""
    from matplotlib.figure import Figure

    names = []
    for cell, by_controller in cells(rows).items():
        fig = Figure(figsize=(3.2 * len(BOXED), 3.6), layout="constrained")
        axes = fig.subplots(1, len(BOXED))
        labels = list(by_controller)
        for ax, column in zip(axes, BOXED, strict=True):
            data = [
                [r[column] for r in _ok(runs) if math.isfinite(r[column])] for runs in by_controller.values()
            ]
            ax.boxplot(data, tick_labels=labels)
            ax.set_title(dict((c, h) for c, h, _ in SHOWN)[column], fontsize=9)
            ax.tick_params(axis="x", labelrotation=30, labelsize=8)
            ax.grid(axis="y", alpha=0.3)
        fig.suptitle(_cell_name(cell))
        fig.savefig(out_dir / _cell_file(cell), dpi=90)
        names.append(_cell_file(cell))
    return names
