"""The paper's Figs. 3-6 from the runs, as PNG files (matplotlib's Agg canvas, no pyplot state).

matplotlib is optional (the `report` extra): it is imported when the figures are drawn, not before.
"""

from pathlib import Path

import numpy as np

from autopilot.steplog import ERROR_COLUMNS, THRUST_COLUMNS
from sim.experiment.report import PAPER_NAME
from sim.experiment.run import Run

COLOURS = {"smc": "tab:green", "coc-paper": "tab:red", "lqr": "tab:blue", "coc": "tab:orange"}
BAR_ORDER = ("smc", "coc-paper", "lqr", "coc")  # Fig. 6's order, then Tidehold's coc
POSE_LABELS = ["x [m]", "y [m]", "z [m]", "φ [deg]", "θ [deg]", "ψ [deg]"]
# Fig. 4 smoothing: k̄_n = 0.95 k̄_{n-1} + 0.05 k_n, k̄_1 = 1 (docs/reference.md, the Fig. 4 smoothing)
EMA_WEIGHT = 0.05
PAPER_THRUST_DIVISOR = 500.0  # the paper's Fig. 5 plots F/500 (docs/reference.md, the thrust allocation)


def _pose_error(run: Run) -> np.ndarray:
    """(steps, 6) position error [m] and attitude error [deg]."""
    e = run.columns(ERROR_COLUMNS[:6]).copy()
    e[:, 3:] = np.degrees(e[:, 3:])
    return e


def smoothed_share(run: Run) -> np.ndarray:
    """Fig. 4's k̄: the EMA of k = x_δ / e per pose component (k = 0 where e = 0), k̄_1 = 1. (steps, 6)"""
    e = run.columns(ERROR_COLUMNS[:6])
    x_delta = run.columns([f"xdelta_{c[2:]}" for c in ERROR_COLUMNS[:6]])
    k = np.divide(x_delta, e, out=np.zeros_like(e), where=e != 0)
    k_bar = np.empty_like(k)
    k_bar[0] = 1.0
    for n in range(1, len(k)):
        k_bar[n] = (1 - EMA_WEIGHT) * k_bar[n - 1] + EMA_WEIGHT * k[n]
    return k_bar


def _deviations(fig, runs: dict[str, Run]) -> None:
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    for name, run in runs.items():
        e = _pose_error(run)
        for j, ax in enumerate(axes):
            ax.plot(
                run.column("step"), e[:, j], lw=0.9, color=COLOURS.get(name), label=PAPER_NAME.get(name, name)
            )
    for ax, label in zip(axes, POSE_LABELS, strict=True):
        ax.set_ylabel(f"error {label}")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("iteration")
    axes[0].legend(loc="lower right")
    fig.suptitle("Fig. 3: 6-DOF deviations from the target")


def _shares(fig, run: Run, title: str) -> None:
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    n, e, k_bar = run.column("step"), _pose_error(run), smoothed_share(run)
    for j, ax in enumerate(axes):
        ax.fill_between(n, 0.0, e[:, j], color="pink", lw=0, label="e (whole deviation)")
        ax.fill_between(
            n, 0.0, e[:, j] * k_bar[:, j], color="purple", alpha=0.8, lw=0, label="e ⊙ k̄ (x_δ share)"
        )
        ax.set_ylabel(f"error {POSE_LABELS[j]}")
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("iteration")
    axes[0].legend(loc="lower right")
    fig.suptitle(f"Fig. 4: {title} sub-deviations (k = x_δ / e, smoothed k̄ₙ = 0.95 k̄ₙ₋₁ + 0.05 kₙ)")


def _thrusts(fig, runs: dict[str, Run], paper_scale: bool) -> None:
    divisor = PAPER_THRUST_DIVISOR if paper_scale else 1.0
    unit = "F / 500 [N/500]" if paper_scale else "F [N]"
    axes = np.atleast_1d(fig.subplots(len(runs), 1, sharex=True))
    for ax, (name, run) in zip(axes, runs.items(), strict=True):
        f = run.columns(THRUST_COLUMNS) / divisor
        for i, col in enumerate(THRUST_COLUMNS):
            ax.plot(run.column("step"), f[:, i], lw=0.7, label=col)
        ax.set_title(PAPER_NAME.get(name, name), fontsize=10)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=8, fontsize=8, loc="upper right")
    axes[-1].set_xlabel("iteration")
    title = "Fig. 5: thruster forces" + (
        " (plotted as F/500, as the paper does: multiply by 500 for N)" if paper_scale else ""
    )
    fig.suptitle(title)


def _segment_costs(fig, segments: dict[str, np.ndarray], authors: tuple[str, dict] | None) -> None:
    ax = fig.subplots()
    names = [n for n in BAR_ORDER if n in segments] + [n for n in segments if n not in BAR_ORDER]
    width = 0.8 / len(names)
    s = np.arange(1, 11)
    for i, name in enumerate(names):
        x = s - 0.4 + width * (i + 0.5)
        ax.bar(x, segments[name], width, color=COLOURS.get(name), label=PAPER_NAME.get(name, name))
        if authors is not None and name in authors[1]:
            label = authors[0] if i == 0 else None
            ax.plot(x, 10.0 ** np.array(authors[1][name]), "k_", ms=12, mew=2, label=label)
    ax.set_yscale("log")
    ax.set_xticks(s)
    ax.set_xlabel("segment (200 iterations each)")
    ax.set_ylabel("segment cost Σ J_step (log scale)")
    ax.grid(axis="y", alpha=0.3)
    fig.legend(loc="outside right upper")
    fig.suptitle("Fig. 6: control cost per segment")


def write_figures(
    out_dir: Path,
    runs: dict[str, Run],
    segments: dict[str, np.ndarray],
    paper_scale: bool,
    authors: tuple[str, dict] | None = None,
) -> list[str]:
    """Draw Figs. 3-6 into out_dir; returns the file names written (Fig. 4 for each COC that ran).

    Parameters
    ----------
    out_dir : Path
    runs : dict of controller name → Run
    segments : dict of controller name → (10,) raw segment cost sums
    paper_scale : plot thrust as F/500 like the paper (for paper-auv) rather than in N
    authors : (source, controller → 10 log10 segment costs) of the authors' run, drawn as markers on Fig. 6
    """
    from matplotlib.figure import Figure

    plots = {
        "fig3_deviations.png": ((11, 8), lambda fig: _deviations(fig, runs)),
        "fig5_thrusts.png": ((11, 2.6 * len(runs) + 2), lambda fig: _thrusts(fig, runs, paper_scale)),
        "fig6_segment_costs.png": ((9, 5), lambda fig: _segment_costs(fig, segments, authors)),
    }
    for name, file_name in (("coc-paper", "fig4_coc_shares.png"), ("coc", "fig4_coc_wellposed_shares.png")):
        if name in runs:
            plots[file_name] = ((11, 8), lambda fig, r=runs[name], t=PAPER_NAME[name]: _shares(fig, r, t))
    for file_name, (size, draw) in sorted(plots.items()):
        fig = Figure(figsize=size, layout="constrained")
        draw(fig)
        fig.savefig(out_dir / file_name, dpi=110)
    return sorted(plots)
