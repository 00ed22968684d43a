"""Benchmark of the campaign's throughput: runs per second on one process, two processes and a Dask cluster.

    python benchmarks/bench_campaign.py      (with the project and the 'cluster' extra installed)

The same runs (bluerov2-heavy, two scenarios, three controllers, three seeds, no sensor noise) go through
`sim.experiment.campaign.run_campaign`, the code path of `tidehold-experiment campaign`, on: a pool of one
process (`--jobs 1`), a pool of two (`--jobs 2`), and a local Dask cluster of two worker processes (one thread
each) started here, reached by its address as `--cluster` reaches one. Each executor is started, and every
worker has flown one run, before the clock starts. Beside them: the in-process cost of one run (median of
three). Target: the two-process and Dask throughputs at least 1.7 × the one-process one. The machine may be
shared: the ratios are measured in the same run, and say more than the absolute numbers.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import contextlib
import platform
import statistics
import tempfile
import time
from pathlib import Path

from sim.experiment import campaign
from sim.experiment.campaign import RunSpec

VEHICLE = "bluerov2-heavy"
SCENARIOS = ("constant", "gauss-markov")
CONTROLLERS = ("lqr", "smc", "coc-paper")
SEEDS = (1, 2, 3)
WARM_UP_SEED = 1000  # one run per worker before timing (imports, caches), not among the timed runs
IN_PROCESS_REPEATS = 3
TARGET_SPEEDUP = 1.7


@contextlib.contextmanager
def dask_cluster(workers: int):
    """A local Dask scheduler and `workers` one-thread worker processes on loopback; yields its address."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        yield cluster.scheduler_address


def throughput(specs: list[RunSpec], jobs: int, cluster: str | None = None) -> tuple[float, int]:
    """Runs per second of `specs` on a warmed-up executor, and how many failed."""
    warm_up = [RunSpec(VEHICLE, "constant", WARM_UP_SEED + i, "lqr", "off") for i in range(jobs)]
    with campaign.executor_for(jobs, cluster) as executor, tempfile.TemporaryDirectory() as folder:
        list(executor.map(campaign.execute, warm_up))
        runs_file = campaign.RunsFile(Path(folder) / "runs.csv")
        failed = 0

        def count(row: dict) -> None:
            nonlocal failed
            failed += row["status"] != "ok"

        start = time.perf_counter()
        campaign.run_campaign(specs, runs_file, executor, count)
        wall_s = time.perf_counter() - start
        runs_file.close()
    return len(specs) / wall_s, failed


def in_process_s(spec: RunSpec) -> float:
    """The median wall time of `campaign.execute(spec)` in this process [s]."""
    campaign.execute(spec)  # warm-up
    return statistics.median(campaign.execute(spec)["wall_s"] for _ in range(IN_PROCESS_REPEATS))


def main() -> None:
    specs, _ = campaign.plan([VEHICLE], SCENARIOS, CONTROLLERS, SEEDS, ["off"])
    cells = f"{VEHICLE} × {', '.join(SCENARIOS)} × {', '.join(CONTROLLERS)} × seeds {SEEDS[0]}-{SEEDS[-1]}"
    print(f"bench_campaign: {len(specs)} runs ({cells}), Python {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} before")
    one_run_s = in_process_s(RunSpec(VEHICLE, "constant", 1, "lqr", "off"))
    one, failed_one = throughput(specs, 1)
    two, failed_two = throughput(specs, 2)
    with dask_cluster(2) as address:
        dask, failed_dask = throughput(specs, 2, address)
    rows = [
        ["in process, one run", f"{one_run_s:.3f} s", f"{1 / one_run_s:.2f}", "", "", ""],
        ["--jobs 1", "", f"{one:.2f}", "1.00", "", str(failed_one)],
        ["--jobs 2", "", f"{two:.2f}", f"{two / one:.2f}", f"≥ {TARGET_SPEEDUP}", str(failed_two)],
        ["Dask, 2 workers", "", f"{dask:.2f}", f"{dask / one:.2f}", f"≥ {TARGET_SPEEDUP}", str(failed_dask)],
    ]
    header = ["executor", "wall per run", "runs/s", "× --jobs 1", "target", "failed"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print(f"load average {os.getloadavg()[0]:.1f} after (a load above the CPU count leaves no core to gain)")


if __name__ == "__main__":
    main()
