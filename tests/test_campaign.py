"""`tidehold-experiment campaign` as a user runs it: resumable runs.csv, skipped combinations, failed runs
recorded, bad flags refused, the same rows from local processes and a real Dask cluster, and summary.md."""

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest
from sitl_support import free_tcp_port

from sim.experiment import campaign
from sim.experiment.campaign import RUN_COLUMNS, RunSpec, executor_for, read_runs, run_campaign
from sim.experiment.summary import TARGETS, build_summary, cells, targets

TIMEOUT_S = 300
# Four quick runs: bluerov2-heavy (0.5 s a run), two seeds, LQR and SMC, no sensor noise
CELLS = ["--vehicles", "bluerov2-heavy", "--scenarios", "load-change,constant", "--controllers", "lqr,smc",
         "--sensor-noise", "off", "--jobs", "2"]  # fmt: skip
QUICK = [*CELLS, "--seeds", "2"]
METRICS = [c for c in RUN_COLUMNS if c not in ("wall_s", "cpu_s")]


def experiment(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim.experiment.cli", "campaign", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )


def rows_of(out: Path) -> list[dict]:
    with (out / "runs.csv").open() as f:
        return list(csv.DictReader(f))


def keyed(rows: list[dict]) -> dict[tuple, dict]:
    return {tuple(r[c] for c in campaign.KEY_COLUMNS): r for r in rows}


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("quick")
    done = experiment("--out", str(out), *QUICK)
    assert done.returncode == 0, done.stderr
    return out, done


def test_runs_csv_has_one_row_per_run_and_says_what_it_skipped(quick):
    out, done = quick
    rows = rows_of(out)
    assert list(rows[0]) == RUN_COLUMNS
    runs = sorted((r["seed"], r["controller"]) for r in rows)
    assert runs == [("1", "lqr"), ("1", "smc"), ("2", "lqr"), ("2", "smc")]
    assert {(r["vehicle"], r["scenario"], r["sensor_noise"], r["status"]) for r in rows} == {
        ("bluerov2-heavy", "constant", "off", "ok")
    }
    assert "skipping load-change on bluerov2-heavy: scenario 'load-change' is paper-auv's" in done.stderr
    for row in rows:
        assert all(math.isfinite(float(row[f"seg{s}_log10"])) for s in range(1, 11))
        assert 0 < float(row["rms_position_m"]) < 1 and row["diverged"] == "False"
        assert float(row["peak_abs_thrust_n"]) <= 51.4 and float(row["energy_n2_s"]) > 0
    assert "4/4 runs" in done.stderr and "0 failed" in done.stderr  # the progress bar
    assert (out / "summary.md").exists() and (out / "box_bluerov2-heavy_constant_off.png").exists()


def test_a_rerun_skips_what_is_there_and_adds_only_what_is_missing(quick, tmp_path):
    out, _ = quick
    (tmp_path / "runs.csv").write_bytes((out / "runs.csv").read_bytes())
    again = experiment("--out", str(tmp_path), *QUICK)
    assert again.returncode == 0, again.stderr
    assert "4 of 4 runs already in" in again.stderr
    assert rows_of(tmp_path) == rows_of(out)
    more = experiment("--out", str(tmp_path), *CELLS, "--seeds", "3")
    assert more.returncode == 0, more.stderr
    rows = rows_of(tmp_path)
    assert len(rows) == 6 and rows[:4] == rows_of(out)
    assert {r["seed"] for r in rows[4:]} == {"3"}


def test_an_interrupted_row_is_dropped_and_run_again(quick, tmp_path):
    out, _ = quick
    text = (out / "runs.csv").read_text()
    (tmp_path / "runs.csv").write_text(text[: len(text) - 40])  # the last row cut short
    again = experiment("--out", str(tmp_path), *QUICK)
    assert again.returncode == 0, again.stderr
    assert "3 of 4 runs already in" in again.stderr
    assert keyed(rows_of(tmp_path)).keys() == keyed(rows_of(out)).keys()


def test_a_run_swept_more_than_10_m_away_is_a_diverged_row_with_its_metrics():
    """bluerov2-heavy cannot hold against the ocean current (S.4's series, sized for the 4825 kg AUV)."""
    row = campaign.execute(RunSpec("bluerov2-heavy", "ocean-current", 1, "lqr", "off"))
    assert row["status"] == "ok" and row["diverged"] is True
    assert row["rms_position_m"] > campaign.DIVERGED_POSITION_ERROR_M
    assert row["saturation_fraction"] > 0.5  # it tried: the thrusters at their limits most of the run


def explode_on_smc(spec: RunSpec) -> dict:
    """A run function that raises for SMC (module level, so worker processes can unpickle it)."""
    if spec.controller == "smc":
        raise RuntimeError("the thrusters caught fire")
    return campaign.execute(spec)


def test_a_run_that_raises_is_recorded_as_failed_and_the_others_go_on(tmp_path):
    specs, _ = campaign.plan(["bluerov2-heavy"], ["constant"], ["lqr", "smc"], [1, 2], ["off"])
    runs_file = campaign.RunsFile(tmp_path / "runs.csv")
    with executor_for(2) as executor:
        assert run_campaign(specs, runs_file, executor, execute_run=explode_on_smc) == 4
    runs_file.close()
    rows = read_runs(tmp_path / "runs.csv")
    failed = [r for r in rows if r["status"] == "failed"]
    assert sorted(r["seed"] for r in failed) == [1, 2] and {r["controller"] for r in failed} == {"smc"}
    assert all(r["error"] == "RuntimeError: the thrusters caught fire" for r in failed)
    assert all(math.isnan(r["rms_position_m"]) for r in failed)
    assert all(r["status"] == "ok" and r["rms_position_m"] > 0 for r in rows if r["controller"] == "lqr")
    summary = build_summary(rows, [])
    assert "## Failed runs" in summary and "the thrusters caught fire" in summary


BAD = [
    (["--vehicles", "submarine"], "unknown vehicle 'submarine'"),
    (["--scenarios", "storm"], "unknown scenario 'storm'"),
    (["--controllers", "lqr,pid"], "unknown controller 'pid'"),
    (["--seeds", "0"], "'0' is not an integer ≥ 1"),
    (["--seed-base", "-3"], "'-3' is not an integer ≥ 0"),
    (["--jobs", "0"], "'0' is not an integer ≥ 1"),
    (["--sensor-noise", "loud"], "invalid choice: 'loud'"),
]


@pytest.mark.parametrize(("args", "message"), BAD)
def test_bad_flags_are_refused_with_a_message_and_nothing_run(tmp_path, args, message):
    done = experiment("--out", str(tmp_path / "c"), *args)
    assert done.returncode == 2
    [line] = done.stderr.splitlines()
    assert line.startswith("tidehold-experiment campaign: error: ") and message in line
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize(
    ("address", "message"),
    [
        (f"tcp://127.0.0.1:{free_tcp_port()}", "cannot reach the Dask scheduler at tcp://127.0.0.1:"),
        ("garbage", "--cluster 'garbage' is not a scheduler address (tcp://HOST:PORT)"),
    ],
)
def test_an_unreachable_cluster_is_one_line_and_exit_2(tmp_path, address, message):
    one_run = ["--vehicles", "bluerov2-heavy", "--scenarios", "constant", "--controllers", "lqr"]
    done = experiment("--out", str(tmp_path / "c"), *one_run, "--seeds", "1", "--cluster", address)
    assert done.returncode == 2
    [line] = done.stderr.strip().splitlines()
    assert line.startswith("tidehold-experiment: error: ") and message in line
    assert not (tmp_path / "c").exists()


def test_a_dask_cluster_gives_the_rows_of_local_processes(quick, tmp_path):
    """A real scheduler and two worker processes on loopback ports; the campaign connects to it by address."""
    distributed = pytest.importorskip("distributed")
    out, _ = quick
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
        dashboard_address=None,
    ) as cluster:  # fmt: skip
        done = experiment("--out", str(tmp_path), *QUICK, "--cluster", cluster.scheduler_address)
    assert done.returncode == 0, done.stderr
    local, remote = keyed(rows_of(out)), keyed(rows_of(tmp_path))
    assert remote.keys() == local.keys()
    for key, row in remote.items():  # deterministic: bit for bit, wherever the run ran
        assert [row[c] for c in METRICS] == [local[key][c] for c in METRICS]


@pytest.mark.slow
def test_a_small_campaign_writes_the_summary_with_its_targets_table(tmp_path):
    """Two seeds, one scenario per vehicle, every controller, sensor noise both ways."""
    done = experiment("--out", str(tmp_path), "--scenarios", "constant", "--seeds", "2", "--jobs", "2")
    assert done.returncode == 0, done.stderr
    assert "skipping sensor noise 'preset' on paper-auv" in done.stderr
    rows = read_runs(tmp_path / "runs.csv")
    grouped = cells(rows)
    assert set(grouped) == {
        ("paper-auv", "constant", "off"),
        ("bluerov2-heavy", "constant", "off"),
        ("bluerov2-heavy", "constant", "preset"),
    }
    summary = (tmp_path / "summary.md").read_text()
    header = "| cell | " + " | ".join(TARGETS) + " |"
    assert header in summary
    for cell in grouped:
        assert f"| {cell[0]} × {cell[1]}, sensor noise {cell[2]} |" in summary
        assert (tmp_path / "box_{}_{}_{}.png".format(*cell)).stat().st_size > 10_000
    # The checks read real numbers: coc meets targets 1 (accuracy), 2 (cheaper than SMC) and 4 (no divergence)
    # in every cell, with and without sensor noise.
    for cell, by_controller in grouped.items():
        verdicts = targets(cell, by_controller)
        assert verdicts[0].startswith("pass ("), (cell, verdicts[0])
        assert verdicts[1].startswith("pass ("), (cell, verdicts[1])
        assert verdicts[3] == "pass (0 diverged, 0 failed of 2)"
        assert all(v.startswith(("pass (", "**fail** (")) for v in verdicts)


def synthetic(controller: str, seed: int, **values: float) -> dict:
    row = dict.fromkeys(campaign.METRIC_COLUMNS, 1.0) | {"status": "ok", "diverged": False, "error": ""}
    return row | {"vehicle": "paper-auv", "scenario": "current", "sensor_noise": "off", "seed": seed,
                  "controller": controller} | values  # fmt: skip


def test_the_targets_read_the_medians_against_lqr_and_smc():
    """paper-auv × current can be compensated: target 1 asks ≤ 0.5 × LQR's error, target 3 LQR's − 0.1."""
    lqr = [synthetic("lqr", s, rms_position_m=1.0, cost_after_onset_log10=5.0 + 0.01 * s) for s in (1, 2, 3)]
    smc = [synthetic("smc", s, cost_log10=6.0, mean_abs_thrust_n=10.0, energy_n2_s=100.0) for s in (1, 2, 3)]
    coc = [
        synthetic("coc", 1, rms_position_m=0.4, cost_log10=5.5, mean_abs_thrust_n=8.0, energy_n2_s=95.0,
                  cost_after_onset_log10=4.85, seg3_log10=1.02),
        synthetic("coc", 2, rms_position_m=0.45, cost_log10=5.6, mean_abs_thrust_n=9.2, energy_n2_s=90.0,
                  cost_after_onset_log10=4.95, diverged=True),
        synthetic("coc", 3, rms_position_m=0.9, cost_log10=5.7, mean_abs_thrust_n=9.5, energy_n2_s=80.0,
                  cost_after_onset_log10=4.9),
    ]  # fmt: skip
    verdicts = targets(("paper-auv", "current", "off"), {"lqr": lqr, "smc": smc, "coc": coc})
    assert verdicts == [
        "pass (0.45 × LQR's, target ≤ 0.5)",
        "**fail** (log10 cost -0.400, mean abs F 0.92 ×, energy 0.90 × SMC's)",
        "pass (-0.120 vs LQR's, target ≤ -0.1)",
        "**fail** (1 diverged, 0 failed of 3)",
        "**fail** (IQR 0.050, target ≤ 0.033)",
        "pass (max |Δ log10| 0.0000, target ≤ 0.01)",
    ]
    no_smc = targets(("paper-auv", "current", "off"), {"lqr": lqr, "coc": coc})
    assert no_smc[1] == "n/a (no smc runs)"
    assert targets(("paper-auv", "current", "off"), {"lqr": lqr}) == ["n/a (no coc runs)"] * len(TARGETS)
