"""`tidehold-experiment paper` as a user runs it: a subprocess writing logs, segment costs, figures, report.

Reference numbers: the authors' LQR log10 segment costs 1-5 (docs/reference.md, the authors' results:
2025-01-11 = Fig. 6); segments 1-5 see no current (it starts at iteration 999), so LQR is deterministic there.
"""

import csv
import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from autopilot.steplog import COLUMNS, LEADING_COLUMNS, StepLog
from sim.experiment.cli import Progress, main

PAPER_LQR_LOG10 = [5.820, 5.270, 5.066, 4.865, 4.668]
INITIAL_ERROR = [-5.0, -5.0, 10.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
FIGURES = ["fig3_deviations.png", "fig5_thrusts.png", "fig6_segment_costs.png"]
TIMEOUT_S = 120


def experiment(*args: str) -> subprocess.CompletedProcess:
    """Run the CLI (the console script's `main`) in a fresh interpreter."""
    return subprocess.run(
        [sys.executable, "-m", "sim.experiment.cli", *args], capture_output=True, text=True, timeout=TIMEOUT_S
    )


def read_segments(out: Path) -> dict[str, np.ndarray]:
    with (out / "segments.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["controller", *(f"seg{s}" for s in range(1, 11))]
    return {r[0]: np.array([float(x) for x in r[1:]]) for r in rows[1:]}


@pytest.fixture(scope="module")
def lqr_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lqr")
    done = experiment("paper", "--out", str(out), "--controllers", "lqr")
    assert done.returncode == 0, done.stderr
    return out


def test_log_has_the_contract_header_and_one_row_per_iteration(lqr_out):
    with (lqr_out / "lqr.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == COLUMNS
    assert rows[0][: len(LEADING_COLUMNS)] == LEADING_COLUMNS
    assert len(rows) - 1 == 1999
    assert [int(rows[1][0]), int(rows[-1][0])] == [1, 1999]


def test_first_row_is_the_papers_initial_error(lqr_out):
    with (lqr_out / "lqr.csv").open() as f:
        header, first = next(csv.reader(f)), next(csv.reader(f))
    row = dict(zip(header, first, strict=True))
    assert [float(row[c]) for c in LEADING_COLUMNS[2:14]] == INITIAL_ERROR
    assert float(row["t"]) == 0.0


def test_log_floats_read_back_exactly(lqr_out):
    """Full precision: every float is its repr, so runs compare line by line."""
    with (lqr_out / "lqr.csv").open() as f:
        next(f)
        fields = next(f).strip().split(",")
    tau_x = fields[COLUMNS.index("tau_X")]
    assert repr(float(tau_x)) == tau_x
    assert len(tau_x.replace("-", "").replace(".", "")) > 12  # not rounded to a few digits


def test_lqr_segment_costs_match_the_paper(lqr_out):
    segments = read_segments(lqr_out)
    assert list(segments) == ["lqr"]
    np.testing.assert_allclose(np.log10(segments["lqr"][:5]), PAPER_LQR_LOG10, atol=0.002)


def test_figures_are_real_images(lqr_out):
    from matplotlib.image import imread

    for name in FIGURES:
        image = imread(lqr_out / name)
        assert image.shape[0] > 300 and image.shape[1] > 600, name
        assert image[..., :3].std() > 0.05, f"{name} looks blank"
    assert not (lqr_out / "fig4_coc_shares.png").exists()  # Fig. 4 is COC's


def test_report_shows_the_cost_table_beside_the_paper(lqr_out):
    report = (lqr_out / "report.md").read_text(encoding="utf-8")
    assert "| controller | source | seg1 |" in report
    assert "| LQR | this run | 5.820 | 5.270 | 5.066 | 4.865 | 4.668 |" in report
    assert "| authors 2025-01-11 (Fig. 6) | 5.820 | 5.270 | 5.066 | 4.865 | 4.668 | 4.641 |" in report
    for figure in FIGURES:
        assert f"]({figure})" in report


def test_replayed_current_file_acts_like_the_same_current_built_in(tmp_path):
    """A constant series replayed from CSV is exactly the `constant` scenario (0.5 m/s along [1,1,1]/√3)."""
    c = 0.5 / math.sqrt(3.0)
    current = tmp_path / "current.csv"
    current.write_text(f"iteration,cx,cy,cz\n1,{c!r},{c!r},{c!r}\n")
    replay, built_in = tmp_path / "replay", tmp_path / "built-in"
    for out, extra in ((replay, ["--current-file", str(current)]), (built_in, ["--scenario", "constant"])):
        done = experiment("paper", "--out", str(out), "--controllers", "lqr", *extra)
        assert done.returncode == 0, done.stderr
    replayed, reference = read_segments(replay)["lqr"], read_segments(built_in)["lqr"]
    np.testing.assert_array_equal(replayed, reference)
    np.testing.assert_allclose(np.log10(replayed[:5]), PAPER_LQR_LOG10, atol=0.002)  # no current before 999
    assert f"replayed from `{current}`" in (replay / "report.md").read_text(encoding="utf-8")


def bad_current_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    bad_header = tmp_path / "bad-header.csv"
    bad_header.write_text("n,u,v,w\n1,0,0,0\n")
    not_numeric = tmp_path / "not-numeric.csv"
    not_numeric.write_text("iteration,cx,cy,cz\n1,0,0,0\n2,0.1,fast,0\n")
    return {
        "missing": (tmp_path / "nowhere.csv", "does not exist"),
        "bad header": (bad_header, "bad-header.csv:1: header"),
        "non-numeric row": (not_numeric, "not-numeric.csv:3:"),
    }


def experiment_in_process(capsys, *args: str) -> tuple[int, str]:
    """The CLI's `main` in this process (cheaper than a subprocess): its exit status and stderr."""
    try:
        status = main(list(args))
    except SystemExit as exc:  # argparse's exit on a bad flag
        status = exc.code
    return status, capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--controllers", "lqr,pid"], "unknown controller 'pid'"),
        (["--scenario", "storm"], "invalid choice: 'storm'"),
        (["--vehicle", "submarine"], "unknown vehicle 'submarine'"),
        (["--seed", "abc"], "invalid int value: 'abc'"),
        (["--integrator", "euler"], "invalid choice: 'euler'"),
        (["--vehicle", "bluerov2-heavy", "--scenario", "load-change"], "'load-change' is paper-auv's"),
    ],
)
def test_bad_flags_end_with_a_message(tmp_path, capsys, args, message):
    status, stderr = experiment_in_process(capsys, "paper", "--out", str(tmp_path / "out"), *args)
    assert status == 2
    assert message in stderr
    assert not (tmp_path / "out").exists()  # nothing was run


@pytest.mark.parametrize("case", ["missing", "bad header", "non-numeric row"])
def test_bad_current_files_are_named_with_their_fault(tmp_path, capsys, case):
    path, message = bad_current_files(tmp_path)[case]
    out = str(tmp_path / "out")
    status, stderr = experiment_in_process(capsys, "paper", "--out", out, "--current-file", str(path))
    assert status == 2
    assert message in stderr


def test_output_that_is_a_file_is_refused(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("not a directory")
    status, stderr = experiment_in_process(capsys, "paper", "--out", str(taken))
    assert status == 2
    assert "is not a directory" in stderr


def test_a_user_sees_a_message_not_a_traceback(tmp_path):
    """The same failures through a real process: a bad flag, and a malformed file found after parsing."""
    path, message = bad_current_files(tmp_path)["non-numeric row"]
    for args, expected in (
        (["--controllers", "pid"], "unknown controller 'pid'"),
        (["--current-file", str(path)], message),
    ):
        done = experiment("paper", "--out", str(tmp_path / "out"), *args)
        assert done.returncode == 2
        assert expected in done.stderr
        assert "Traceback" not in done.stderr


def test_progress_bar_draws_only_for_long_work():
    quick, slow = io.StringIO(), io.StringIO()
    for stream, delay_s in ((quick, 60.0), (slow, 0.0)):
        bar = Progress(4, stream, delay_s)
        for _ in range(4):
            bar.advance()
        bar.close()
    assert quick.getvalue() == ""
    assert "[" + "#" * Progress.WIDTH + "] 100%" in slow.getvalue()
    assert slow.getvalue().endswith("\n")


def test_step_log_round_trips_floats_and_writes_flags_as_integers(tmp_path):
    """The writer the SITL shares: any prefix of the columns, floats back bit for bit, step/active as ints."""
    path = tmp_path / "log.csv"
    columns = ["step", "t", "e_x", "active"]
    values = [7.0, 0.1 + 0.2, -1 / 3, True]
    with StepLog(path, columns) as log:
        log.write(values)
    header, row = path.read_text().splitlines()
    assert header == "step,t,e_x,active"
    assert row.split(",")[0::3] == ["7", "1"]
    assert [float(x) for x in row.split(",")[1:3]] == values[1:3]
    with StepLog(tmp_path / "short.csv", columns) as log, pytest.raises(ValueError, match="4 values"):
        log.write([1.0, 2.0])
