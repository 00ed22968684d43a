"""The experiment's report (Markdown): this run's numbers beside the paper's, and why they differ.

Pure: `build_report` turns runs into text; the CLI writes it. The paper's numbers below are those of
docs/reference.md (the authors' results): the authors' 2025-01-11 MATLAB run, whose `data.mat` holds exactly
the bar heights of the published Fig. 6.
"""

from dataclasses import dataclass

import numpy as np

from sim.experiment.run import Run, segment_sums

PAPER_NAME = {"lqr": "LQR", "smc": "SMC", "coc-paper": "COC", "coc": "coc (well-posed)"}

# log10 of the per-segment cost sums, authors 2025-01-11 (= Fig. 6; docs/reference.md).
AUTHORS_LOG10_SEGMENT_COST = {
    "lqr": (5.8201, 5.2696, 5.0659, 4.8655, 4.6677, 4.6405, 4.5916, 4.4900, 4.3527, 4.2851),
    "smc": (8.5689, 8.1445, 7.9380, 7.7631, 7.3070, 6.5993, 7.0392, 6.8042, 6.5094, 6.3045),
    "coc-paper": (7.0721, 5.8904, 1.3502, 1.0741, 0.7953, 4.0717, 4.2570, 4.2379, 4.1451, 4.1397),
}
# The same for the paper's variants on paper-auv (docs/reference.md, the authors' results), each with its
# source; their costs weight Q as the scenario does (S.4: 1000 Q, S.6: 200 Q).
AUTHORS_VARIANT_LOG10_SEGMENT_COST = {
    "increasing": (
        "authors 2025-02-19",
        {
            "lqr": (6.2247, 5.6203, 5.4585, 5.3694, 5.2904, 5.2286, 5.3812, 5.8037, 5.7729, 5.7866),
            "smc": (9.5661, 9.1419, 8.9359, 8.7623, 8.3065, 7.4266, 7.4019, 8.0419, 8.0445, 7.9317),
            "coc-paper": (7.7754, 7.4276, 6.9857, 6.5610, 0.6516, 3.2342, 6.9905, 7.3028, 7.1703, 7.1188),
        },
    ),
    "ocean-current": (
        "authors, supplementary S.4",
        {
            "lqr": (8.8354, 8.2130, 8.1271, 8.0565, 7.9867, 8.0224, 8.0431, 8.0191, 7.9757, 7.9437),
            "smc": (9.8002, 9.3616, 9.1184, 8.8439, 8.3576, 7.3922, 7.1624, 7.1500, 7.2240, 7.2456),
            "coc-paper": (8.9095, 7.6279, 6.8273, 3.3643, 3.2225, 6.9597, 6.9792, 7.0170, 7.0058, 7.0772),
        },
    ),
    "load-change": (
        "authors, supplementary S.6",
        {
            "lqr": (8.1380, 7.5149, 7.4290, 7.3586, 7.2912, 7.2268, 7.1657, 7.1087, 7.0525, 6.9966),
            "smc": (9.6238, 9.1953, 8.9788, 8.7788, 8.3236, 7.5076, 7.1341, 7.1423, 7.1440, 7.1469),
            "coc-paper": (8.3905, 7.4004, 5.7188, 2.1231, 2.1217, 2.0877, 2.0461, 2.0052, 2.0116, 2.0056),
        },
    ),
}
# The authors' second run (2025-02-19, `Data/`): the same code, a COC 100× apart after step 1000.
AUTHORS_0219_LOG10_COC = (7.0219, 5.9455, 0.2115, 0.0033, -0.1957, 4.0703, 5.7624, 6.1153, 6.0259, 6.0047)
# An independent Python re-implementation with the same exact (expm) step as ours.
PYTHON_EXPM_LOG10_SMC = (8.5693, 8.1550, 7.9417, 7.8331, 7.5336, 6.9361, 7.0179, 6.7346, 6.6168, 6.4270)
# COC steps with det(L_win) ≥ 1e-75 per segment, authors 2025-01-11.
AUTHORS_COC_ACTIVE_PER_SEGMENT = (93, 73, 0, 0, 0, 0, 0, 0, 0, 0)
# Final errors (iteration 1999) and max |F| over the 8 thrusters, authors 2025-01-11.
AUTHORS_FINAL = {
    "lqr": ((-0.562, -0.422, -0.148), (-0.54, 2.17, -0.15), 4371.0),
    "smc": ((-0.090, -0.035, -0.068), (-0.04, 0.03, -0.11), 232193.0),
    "coc-paper": ((-0.442, -0.375, -0.285), (-0.53, 0.42, -0.48), 79314.0),
}
DETERMINISTIC_SEGMENTS = 5  # the current starts at iteration 999: segments 1-5 see no disturbance

INTEGRATOR_TEXT = {
    "paper": "paper (matrices frozen over each step, solved exactly with a matrix exponential; the authors "
    "use ode15s on the same frozen ODE)",
    "nonlinear": "nonlinear (RK4 on the full Fossen model, quaternion attitude)",
}


@dataclass(frozen=True)
class Setup:
    """How the experiment was run.

    Attributes
    ----------
    scenario : str
        A `sim.scenario.PAPER_KINDS` name.
    vehicle : str
        Preset name.
    dt_s : float
        Control and plant step [s].
    steps : int
        Iterations.
    integrator : str
        "paper" or "nonlinear".
    seed : int
        Seed of the generated disturbances.
    current_file : str or None
        The replayed current CSV, if any.
    sensor_noise : str
        "off" (the controllers saw the true state) or "preset" (the vehicle preset's sensor noise).
    """

    scenario: str
    vehicle: str
    dt_s: float
    steps: int
    integrator: str
    seed: int
    current_file: str | None
    sensor_noise: str = "off"


SENSOR_NOISE_TEXT = {
    "off": "off: the controllers saw the true state",
    "preset": "the vehicle preset's (`[sensor_noise]`, seeded with the seed): the controllers saw the "
    "measured state, the logs hold the error they saw",
}


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(header: list[str], rows: list[list]) -> list[str]:
    return [_row(header), _row(["---"] * len(header)), *(_row(r) for r in rows)]


def _log10(sums: np.ndarray) -> np.ndarray:
    return np.log10(np.maximum(sums, np.finfo(float).tiny))


def _fmt(values, digits: int = 3) -> list[str]:
    return [f"{v:.{digits}f}" for v in values]


def compares_to_paper(setup: Setup) -> bool:
    """Whether the paper's main results apply to this setup: its main scenario on its vehicle."""
    return setup.scenario == "current" and setup.vehicle == "paper-auv"


def authors_segment_costs(setup: Setup) -> tuple[str, dict[str, tuple[float, ...]]] | None:
    """The authors' log10 segment costs for this setup, with their source, or None when there are none."""
    if compares_to_paper(setup):
        return "authors 2025-01-11 (Fig. 6)", AUTHORS_LOG10_SEGMENT_COST
    if setup.vehicle == "paper-auv":
        return AUTHORS_VARIANT_LOG10_SEGMENT_COST.get(setup.scenario)
    return None


def _current_text(setup: Setup) -> str:
    if setup.current_file is not None:
        return f"replayed from `{setup.current_file}`"
    if setup.scenario == "current":
        return f"generated with the statistics of the authors' stored series (seed {setup.seed})"
    return f"generated (seed {setup.seed})"


def _cost_section(setup: Setup, segments: dict[str, np.ndarray]) -> list[str]:
    header = ["controller", "source", *(f"seg{s + 1}" for s in range(10))]
    source, authors = authors_segment_costs(setup) or ("", {})
    rows = []
    for name, sums in segments.items():
        ours = _log10(sums)
        rows.append([PAPER_NAME.get(name, name), "this run", *_fmt(ours)])
        if name in authors:
            paper = np.array(authors[name])
            rows.append(["", source, *_fmt(paper)])
            rows.append(["", "difference", *(f"{d:+.3f}" for d in ours - paper)])
    lines = [
        "## Segment costs, log10",
        "",
        "Segment s sums J_step = eᵀQe + R‖τ‖² over iterations 200(s−1)+1 … 200s−1",
        "(docs/reference.md, the cost); raw sums are in `segments.csv`.",
        "",
        *_table(header, rows),
    ]
    if not authors:
        lines += [
            "",
            "The authors published these costs for paper-auv in the scenarios current, increasing, "
            "ocean-current and load-change only.",
        ]
    elif not compares_to_paper(setup):
        lines += [
            "",
            "The authors' random current in this variant is another realisation than this run's, so only "
            "the segments before it comes on can match.",
        ]
    return lines


def _lqr_text(setup: Setup, ours: np.ndarray, runs: dict[str, Run]) -> str:
    k = DETERMINISTIC_SEGMENTS
    diff = np.abs(ours - np.array(AUTHORS_LOG10_SEGMENT_COST["lqr"]))
    return (
        f"* **LQR** is deterministic: segments 1–{k} (no current yet) differ from the authors' by at most "
        f"{diff[:k].max():.4f}. Segments {k + 1}–10 differ by up to {diff[k:].max():.3f}: they follow the "
        f"current series, which here is {_current_text(setup)}; the authors' follow their stored realisation "
        "(replay it with --current-file to compare these too)."
    )


def _smc_text(setup: Setup, ours: np.ndarray, runs: dict[str, Run]) -> str:
    k = DETERMINISTIC_SEGMENTS
    diff = np.abs(ours - np.array(AUTHORS_LOG10_SEGMENT_COST["smc"]))
    expm = np.abs(ours - np.array(PYTHON_EXPM_LOG10_SMC))
    return (
        f"* **SMC** matches the authors in segments 1–3 (within {diff[:3].max():.3f}), then drifts by up "
        f"to {diff[3:k].max():.3f} before the current: its sign() switching makes it sensitive to the "
        "integration error of each 1 s step, and the authors integrate with ode15s (RelTol 1e-3), where the "
        "paper integrator is exact. An independent Python re-implementation with the exact step "
        f"(docs/reference.md, the authors' results) is within {expm[:k].max():.4f} of this run in "
        f"segments 1–{k} "
        f"({expm[k:].max():.3f} in segments {k + 1}–10, which also follow the current)."
    )


def _coc_text(setup: Setup, ours: np.ndarray, runs: dict[str, Run]) -> str:
    active = segment_sums(runs["coc-paper"], column="active").astype(int)
    return (
        "* **COC** is chaotic: its switch compares a *signed* det(L_win) of a 12×12 window against 1e-75, "
        "and the SMC branch chatters, so rounding-level differences decide which branch runs. Its costs "
        "after the first segments differ between any two implementations, even between the authors' own "
        f"two runs (2025-02-19: {' '.join(_fmt(AUTHORS_0219_LOG10_COC))}). Compare its shape instead: the "
        f"branch is on in {active.tolist()} steps per segment here, {list(AUTHORS_COC_ACTIVE_PER_SEGMENT)} "
        "in the authors' 2025-01-11 run."
    )


def _well_posed_coc_text(setup: Setup, ours: np.ndarray, runs: dict[str, Run]) -> str:
    text = (
        "* **coc** is Tidehold's well-posed COC (docs/coc.md), not the authors' code: it has no costs of "
        "theirs to match."
    )
    if "lqr" in runs:
        lqr = _log10(segment_sums(runs["lqr"]))
        k = DETERMINISTIC_SEGMENTS
        text += (
            f" Before the current (segments 1–{k}) it differs from LQR by at most "
            f"{np.abs(ours[:k] - lqr[:k]).max():.4f} (its estimate sees no disturbance); in segments "
            f"{k + 1}–10 by {' '.join(f'{d:+.3f}' for d in ours[k:] - lqr[k:])}."
        )
    return text


DIFFERENCE_TEXT = {
    "lqr": _lqr_text, "smc": _smc_text, "coc-paper": _coc_text, "coc": _well_posed_coc_text,
}


def _distance_text(name: str, ours: np.ndarray) -> str:
    k = DETERMINISTIC_SEGMENTS
    diff = np.abs(ours - np.array(AUTHORS_LOG10_SEGMENT_COST[name]))
    return (
        f"* **{PAPER_NAME[name]}** differs from the authors' by up to {diff[:k].max():.3f} in segments 1–{k} "
        f"and {diff[k:].max():.3f} in segments {k + 1}–10."
    )


def _differences_section(setup: Setup, segments: dict[str, np.ndarray], runs: dict[str, Run]) -> list[str]:
    lines = ["## What differs, and why", ""]
    if setup.integrator == "paper":
        lines += [DIFFERENCE_TEXT[name](setup, _log10(sums), runs) for name, sums in segments.items()]
    else:
        lines.append(
            "* This run integrates the full nonlinear model (RK4, quaternion attitude), not the paper's "
            "frozen-matrix step, so not even the deterministic segments need to match the paper."
        )
        for name, sums in segments.items():
            ours = _log10(sums)
            own = name == "coc"
            lines.append(_well_posed_coc_text(setup, ours, runs) if own else _distance_text(name, ours))
    return [*lines, ""]


def _activation_section(setup: Setup, runs: dict[str, Run]) -> list[str]:
    if "coc-paper" not in runs:
        return []
    active = segment_sums(runs["coc-paper"], column="active").astype(int)
    rows = [["this run", *active, int(active.sum())]]
    if compares_to_paper(setup):
        rows.append(
            ["authors 2025-01-11", *AUTHORS_COC_ACTIVE_PER_SEGMENT, sum(AUTHORS_COC_ACTIVE_PER_SEGMENT)]
        )
    return [
        "## COC: steps with the disturbance branch on (det(L_win) ≥ ε), per segment",
        "",
        *_table(["source", *(f"seg{s + 1}" for s in range(10)), "total"], rows),
        "",
    ]


def _final_section(setup: Setup, runs: dict[str, Run]) -> list[str]:
    rows = []
    for name, run in runs.items():
        pos = run.columns(["e_x", "e_y", "e_z"])[-1]
        ang = np.degrees(run.columns(["e_phi", "e_theta", "e_psi"])[-1])
        max_f = np.abs(run.columns([f"F{i}" for i in range(1, 9)])).max()
        rows.append(
            [
                PAPER_NAME.get(name, name),
                "this run",
                " ".join(_fmt(pos)),
                " ".join(_fmt(ang, 2)),
                f"{max_f:.0f}",
            ]
        )
        if compares_to_paper(setup) and name in AUTHORS_FINAL:
            p_pos, p_ang, p_f = AUTHORS_FINAL[name]
            rows.append(
                ["", "authors 2025-01-11", " ".join(_fmt(p_pos)), " ".join(_fmt(p_ang, 2)), f"{p_f:.0f}"]
            )
    return [
        f"## Final errors (iteration {setup.steps}) and thrust",
        "",
        *_table(["controller", "source", "e_x e_y e_z [m]", "e_φ e_θ e_ψ [deg]", "max |F| [N]"], rows),
        "",
        "max |F| is over the 8 thrusters and the whole run (the paper's Fig. 5 plots F/500).",
        "",
    ]


def build_report(
    setup: Setup,
    runs: dict[str, Run],
    segments: dict[str, np.ndarray],
    wall_s: dict[str, float],
    figures: list[str],
    figures_note: str = "",
) -> str:
    """The report as Markdown.

    Parameters
    ----------
    setup : Setup
    runs : dict of controller name → Run, in run order
    segments : dict of controller name → (10,) raw segment cost sums (`segment_sums`)
    wall_s : dict of controller name → wall time of its run [s]
    figures : file names of the figures written beside the report
    figures_note : why figures are missing, if they are
    """
    wall = ", ".join(f"{PAPER_NAME.get(n, n)} {t:.2f} s" for n, t in wall_s.items())
    info = [
        [
            "scenario",
            f"`{setup.scenario}` (paper hover: start [45, 45, 110, 0, 0, 0] m/rad with body velocity "
            "(1, 1, 1) m/s, target [50, 50, 100, 0, 0, 0])",
        ],
        ["current", _current_text(setup)],
        ["vehicle", f"`{setup.vehicle}`, {setup.steps} iterations of {setup.dt_s:g} s"],
        ["integrator", INTEGRATOR_TEXT[setup.integrator]],
        ["seed", setup.seed],
        ["sensor noise", SENSOR_NOISE_TEXT[setup.sensor_noise]],
        ["wall time", f"{wall} (total {sum(wall_s.values()):.2f} s)"],
    ]
    lines = [
        "# Tidehold: the paper's hover experiment",
        "",
        *_table(["", ""], info),
        "",
        *_cost_section(setup, segments),
        "",
        *(_differences_section(setup, segments, runs) if compares_to_paper(setup) else []),
        *_activation_section(setup, runs),
        *_final_section(setup, runs),
        "## Figures",
        "",
        *(f"![{f}]({f})" for f in figures),
        *([figures_note] if figures_note else []),
        "",
    ]
    return "\n".join(lines)
