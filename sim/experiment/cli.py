"""`tidehold-experiment`: the paper's experiments in one process, with CSV logs, a report and figures.

    tidehold-experiment paper --out DIR [--controllers lqr,smc,coc-paper,coc] [--scenario current] ...
    tidehold-experiment campaign --out DIR [--vehicles …] [--scenarios …] [--seeds 20] [--jobs N] ...

Bad input ends with a one-line message and exit status 2 (1 for a diverged run or a file that cannot be read
or written), never a traceback.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import argparse
import csv
import importlib.util
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from autopilot.steplog import StepLog
from sim.experiment import campaign
from sim.experiment.campaign import PAPER_VEHICLE, SENSOR_NOISE_MODES, integrator_for
from sim.experiment.report import Setup, authors_segment_costs, build_report
from sim.experiment.run import Run, run, segment_sums
from sim.experiment.summary import build_summary
from sim.model.vehicle import preset_names
from sim.plant import INTEGRATORS
from sim.scenario import PAPER_KINDS, Scenario, paper_scenario
from sim.wire.names import CONTROLLERS

PROG = "tidehold-experiment"

PAPER_EPILOG = f"""\
Each controller flies the paper's hover (as the authors' code runs it): 1999 iterations from
[45, 45, 110, 0, 0, 0] with body velocity (1, 1, 1) m/s to the target [50, 50, 100, 0, 0, 0], the current
from iteration 999. On {PAPER_VEHICLE} an iteration is the paper's 1 s step and the default integrator is
"paper" (the exact frozen-matrix step that reproduces the paper's numbers). On any other vehicle an
iteration is one control step, 1 / control_rate_hz (0.02 s for bluerov2-heavy: 40 s in all, 20 s to reach
the target and 20 s against the current), the default integrator is "nonlinear", and the current acts
through the relative velocity. Keeping the 1999 iterations keeps the meaning of everything the paper
counts in iterations: the current's onset, the ten 200-iteration cost segments and the current series.

Writes into DIR: <controller>.csv (one row per iteration, SI units and rad), segments.csv (raw
segment cost sums), report.md and the figures fig3-fig6 as PNG (these need matplotlib, the "report"
extra).
"""

CAMPAIGN_EPILOG = """\
Each run is the paper's hover (see `paper --help`) for one vehicle, scenario, controller, seed (B … B+N-1)
and sensor-noise setting; load-change exists on paper-auv only, and preset sensor noise only where the
preset has some: other combinations are skipped with a line saying so. Runs go to --jobs local processes,
or to the Dask scheduler at --cluster (the 'cluster' extra). Each finished run is appended to DIR/runs.csv;
rerunning the same command skips the runs already there (failed ones too: delete their rows to retry).
Then DIR/summary.md (medians, IQRs and the targets table per vehicle × scenario × sensor noise) and a box
plot per cell (box_*.png, the 'report' extra). See docs/experiment.md for every column and target.
"""


class Progress:
    """A plain-text progress bar on stderr, drawn only once the work has run for more than `delay_s`.

    Parameters
    ----------
    total : int
        Units of work in all.
    stream : text file
        Where to draw (stderr by default).
    delay_s : float
        Quick jobs finish before this and draw nothing.
    """

    WIDTH = 30
    REDRAW_S = 0.2

    def __init__(self, total: int, stream=None, delay_s: float = 1.0):
        self.total, self.done = total, 0
        self.stream = stream or sys.stderr
        self.label = ""
        self._start = time.monotonic()
        self._delay_s = delay_s
        self._drawn_at: float | None = None

    def advance(self) -> None:
        """One more unit done."""
        self.done += 1
        now = time.monotonic()
        if now - self._start < self._delay_s:
            return
        if self._drawn_at is None or now - self._drawn_at >= self.REDRAW_S or self.done == self.total:
            self._draw(now)

    def _draw(self, now: float) -> None:
        filled = self.WIDTH * self.done // self.total
        bar = "#" * filled + "." * (self.WIDTH - filled)
        percent = 100 * self.done // self.total
        self.stream.write(f"\r{PROG}: [{bar}] {percent:3d}% {now - self._start:5.1f} s  {self.label:<12}")
        self.stream.flush()
        self._drawn_at = now

    def close(self) -> None:
        """End the bar's line, if one was drawn."""
        if self._drawn_at is not None:
            self.stream.write("\n")
            self.stream.flush()


class CampaignProgress(Progress):
    """The campaign's progress bar: runs done of those to do, the ETA at the mean rate so far, failures."""

    def __init__(self, total: int):
        super().__init__(total, delay_s=0.0)  # runs take seconds: draw from the first one done
        self.failed = 0

    def row_done(self, row: dict) -> None:
        """One more run done (its runs.csv row)."""
        self.failed += row["status"] != "ok"
        done = self.done + 1
        eta_s = (time.monotonic() - self._start) / done * (self.total - done)
        self.label = f"{done}/{self.total} runs, ETA {eta_s:.0f} s, {self.failed} failed"
        self.advance()


def _names_from(what: str, known) -> Callable[[str], list[str]]:
    """argparse type of a comma-separated list of `known` names (a controller, …), duplicates dropped."""

    def parse(text: str) -> list[str]:
        names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {', '.join(map(repr, unknown)) or repr(text)}; "
                f"choose from {', '.join(known)}"
            )
        return names

    return parse


_controller_list = _names_from("controller", CONTROLLERS)


def _int_at_least(minimum: int) -> Callable[[str], int]:
    """argparse type of an integer ≥ `minimum` (counts, seeds)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer ≥ {minimum}")
        return value

    return parse


def _vehicle_name(text: str) -> str:
    """argparse type of --vehicle: a shipped preset."""
    if text not in preset_names():
        raise argparse.ArgumentTypeError(f"unknown vehicle {text!r}; presets: {', '.join(preset_names())}")
    return text


class OneLineErrors(argparse.ArgumentParser):
    """An argument parser (and its subcommands' parsers) whose refusal of a command line is one line."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrors(prog=PROG, description="Tidehold's in-process experiments.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    paper = commands.add_parser(
        "paper",
        help="the paper's hover experiment (Figs. 3-6)",
        description="Run the hover experiment of Luan et al. 2025 for each controller and write logs, "
        "a report and figures.",
        epilog=PAPER_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    paper.add_argument(
        "--out", required=True, type=Path, metavar="DIR", help="output directory (created if needed)"
    )
    paper.add_argument(
        "--controllers",
        type=_controller_list,
        default=list(CONTROLLERS),
        metavar="LIST",
        help=f"comma-separated, from {', '.join(CONTROLLERS)} (default: all)",
    )
    paper.add_argument(
        "--scenario", choices=PAPER_KINDS, default="current", help="disturbance (default: current)"
    )
    paper.add_argument(
        "--current-file",
        type=Path,
        metavar="CSV",
        help="replay this current instead: header 'iteration,cx,cy,cz' or 't,cx,cy,cz', world NED m/s",
    )
    paper.add_argument("--seed", type=int, default=0, help="seed of the generated disturbances (default: 0)")
    paper.add_argument(
        "--vehicle",
        type=_vehicle_name,
        default=PAPER_VEHICLE,
        help=f"vehicle preset (default: {PAPER_VEHICLE})",
    )
    paper.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        help=f"plant integrator (default: paper on {PAPER_VEHICLE}, nonlinear on other vehicles)",
    )
    paper.add_argument(
        "--sensor-noise",
        choices=SENSOR_NOISE_MODES,
        default="off",
        help="off: the controllers see the true state; preset: as measured with the vehicle preset's "
        "[sensor_noise], seeded with --seed (default off)",
    )
    add_campaign_parser(commands)
    return parser


def add_campaign_parser(commands) -> None:
    """The `campaign` subcommand's arguments."""
    p = commands.add_parser(
        "campaign",
        help="every vehicle × scenario × controller × seed, with medians, targets and box plots",
        description="Fly every vehicle × scenario × controller × seed × sensor noise and write runs.csv, "
        "summary.md and box plots into DIR. "
        "Resumable: runs already in DIR/runs.csv are skipped.",
        epilog=CAMPAIGN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out", required=True, type=Path, metavar="DIR", help="output directory (created if needed)"
    )
    p.add_argument(
        "--vehicles",
        type=_names_from("vehicle", preset_names()),
        default=[PAPER_VEHICLE, "bluerov2-heavy"],
        metavar="LIST",
        help=f"comma-separated presets (default: {PAPER_VEHICLE},bluerov2-heavy)",
    )
    p.add_argument(
        "--scenarios",
        type=_names_from("scenario", PAPER_KINDS),
        default=list(PAPER_KINDS),
        metavar="LIST",
        help=f"comma-separated, from {', '.join(PAPER_KINDS)} (default: all)",
    )
    p.add_argument(
        "--controllers",
        type=_controller_list,
        default=list(CONTROLLERS),
        metavar="LIST",
        help=f"comma-separated, from {', '.join(CONTROLLERS)} (default: all)",
    )
    p.add_argument(
        "--seeds", type=_int_at_least(1), default=20, metavar="N", help="seeds per cell (default 20)"
    )
    p.add_argument(
        "--seed-base", type=_int_at_least(0), default=1, metavar="B", help="the first seed (default 1)"
    )
    p.add_argument(
        "--sensor-noise",
        choices=(*SENSOR_NOISE_MODES, "both"),
        default="both",
        help="off, preset, or both (default both; presets without sensor noise run 'off' only)",
    )
    p.add_argument(
        "--jobs",
        type=_int_at_least(1),
        default=os.cpu_count() or 1,
        metavar="N",
        help=f"local worker processes (default: the CPU count, {os.cpu_count()})",
    )
    p.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run on this Dask distributed scheduler instead (tcp://HOST:8786; the 'cluster' extra)",
    )


def _run_all(
    scenario: Scenario, controllers: list[str], integrator: str, sensor_noise_seed: int | None
) -> tuple[dict[str, Run], dict[str, float]]:
    """Each controller through the scenario, with a progress bar; returns the runs and wall times [s]."""
    runs, wall_s = {}, {}
    bar = Progress(scenario.steps * len(controllers))
    try:
        for name in controllers:
            bar.label = name
            start = time.perf_counter()
            runs[name] = run(
                scenario, name, integrator, lambda n: bar.advance(), sensor_noise_seed=sensor_noise_seed
            )
            wall_s[name] = time.perf_counter() - start
    finally:
        bar.close()
    return runs, wall_s


def _write_segments(path: Path, segments: dict[str, np.ndarray]) -> None:
    """segments.csv: one row of raw segment cost sums per controller, full precision."""
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["controller", *(f"seg{s + 1}" for s in range(10))])
        for name, sums in segments.items():
            writer.writerow([name, *(repr(float(v)) for v in sums)])


def _figures(
    out: Path, runs: dict[str, Run], segments: dict[str, np.ndarray], setup: Setup
) -> tuple[list[str], str]:
    """Draw the figures and return their file names; without matplotlib, say why there are none."""
    if importlib.util.find_spec("matplotlib") is None:
        return [], "Figures not drawn: matplotlib is not installed (it comes with the 'report' extra)."
    from sim.experiment.figures import write_figures

    authors = authors_segment_costs(setup)
    return write_figures(out, runs, segments, setup.vehicle == PAPER_VEHICLE, authors), ""


def paper_command(args: argparse.Namespace) -> int:
    """`tidehold-experiment paper`: run, then write logs, segments, figures and the report into args.out."""
    scenario = paper_scenario(args.scenario, args.seed, args.current_file, args.vehicle)
    integrator = args.integrator or integrator_for(args.vehicle)
    setup = Setup(
        args.scenario,
        args.vehicle,
        scenario.dt_s,
        scenario.steps,
        integrator,
        args.seed,
        None if args.current_file is None else str(args.current_file),
        args.sensor_noise,
    )
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    noise_seed = args.seed if args.sensor_noise == "preset" else None
    runs, wall_s = _run_all(scenario, args.controllers, integrator, noise_seed)
    segments = {name: segment_sums(r) for name, r in runs.items()}
    for name, r in runs.items():
        with StepLog(out / f"{name}.csv") as log:
            for row in r.table:
                log.write(row)
    _write_segments(out / "segments.csv", segments)
    figures, note = _figures(out, runs, segments, setup)
    if note:
        print(f"{PROG}: {note}", file=sys.stderr)
    (out / "report.md").write_text(
        build_report(setup, runs, segments, wall_s, figures, note), encoding="utf-8"
    )
    print(f"{PROG}: wrote {len(runs)} runs, segments.csv, {len(figures)} figures and report.md into {out}")
    return 0


def campaign_command(args: argparse.Namespace) -> int:
    """`tidehold-experiment campaign`: the runs not yet in DIR/runs.csv, then summary.md and the box plots."""
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    seeds = range(args.seed_base, args.seed_base + args.seeds)
    modes = SENSOR_NOISE_MODES if args.sensor_noise == "both" else (args.sensor_noise,)
    specs, skipped = campaign.plan(args.vehicles, args.scenarios, args.controllers, seeds, modes)
    for line in skipped:
        print(f"{PROG}: {line}", file=sys.stderr)
    with campaign.executor_for(args.jobs, args.cluster) as executor:
        out.mkdir(parents=True, exist_ok=True)
        runs_file = campaign.RunsFile(out / "runs.csv")
        todo = sum(s not in runs_file.done for s in specs)
        if todo < len(specs):
            done = len(specs) - todo
            print(f"{PROG}: {done} of {len(specs)} runs already in {runs_file.path}", file=sys.stderr)
        bar = CampaignProgress(todo)
        try:
            campaign.run_campaign(specs, runs_file, executor, bar.row_done)
        finally:
            bar.close()
            runs_file.close()
    rows = campaign.read_runs(out / "runs.csv")
    figures, note = _box_plots(out, rows)
    if note:
        print(f"{PROG}: {note}", file=sys.stderr)
    (out / "summary.md").write_text(build_summary(rows, figures, note), encoding="utf-8")
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"{PROG}: {len(rows)} runs in {runs_file.path} ({failed} failed); wrote summary.md and "
          f"{len(figures)} box plots into {out}")
    return 0


def _box_plots(out: Path, rows: list[dict]) -> tuple[list[str], str]:
    if importlib.util.find_spec("matplotlib") is None:
        return [], "Box plots not drawn: matplotlib is not installed (it comes with the 'report' extra)."
    from sim.experiment.summary import write_box_plots

    return write_box_plots(out, rows), ""


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    command = campaign_command if args.command == "campaign" else paper_command
    try:
        return command(args)
    except (ValueError, campaign.ClusterError) as exc:  # bad input: scenario, vehicle, file, cluster
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except (FloatingPointError, OSError) as exc:  # a diverged run; a file that cannot be read or written
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\n{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
