"""Benchmark of the campaign's throughput: runs per second on one process, two processes and a Dask cluster.

    python benchmarks/bench_campaign.py      (with the project and the 'cluster' extra installed)

The same runs (bluerov2-heavy, two scenarios, three controllers, three seeds, no sensor noise) go through
`sim.experiment.campaign.run_campaign`, the code path of `tidehold-experiment campaign`, on: a pool of one
process (`--jobs 1`), a pool of two (`--jobs 2`), and a local Dask cluster of two worker processes (one thread
each) started here, reached by its address as `--cluster` reaches one. Each executor is started, and its
workers have flown a run, before the clock starts; the executors take turns, ROUNDS times, and the table
gives the median runs/s of each. Beside them: the in-process cost of one run (median of three). Target: the
two-process and Dask throughputs at least 1.7 × the one-process one. The machine may be shared: the ratios
are measured in the same run, beside the baseline of what two processes gain on a bare CPU-bound task (no
numpy, no I/O) at that moment, the most any executor could gain.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: BLAS threads only contend on tiny matrices

import contextlib
import platform
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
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
BUSY_TASKS, BUSY_LOOPS = 12, 2_000_000  # the bare CPU baseline: about as long as a run each
ROUNDS = 5


@contextlib.contextmanager
def dask_cluster(workers: int):
    """A local Dask scheduler and `workers` one-thread worker processes on loopback; yields its address."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        yield cluster.scheduler_address


def throughput(specs: list[RunSpec], executor) -> tuple[float, float, int]:
    """Runs per second of `specs` through `run_campaign` on `executor` (a fresh runs.csv), the CPUs the runs
    kept busy on average (their CPU time over the wall time), and how many failed."""
    failed, cpu_s = 0, 0.0

    def count(row: dict) -> None:
        nonlocal failed, cpu_s
        failed += row["status"] != "ok"
        cpu_s += row["cpu_s"]

    with tempfile.TemporaryDirectory() as folder:
        runs_file = campaign.RunsFile(Path(folder) / "runs.csv")
        start = time.perf_counter()
        campaign.run_campaign(specs, runs_file, executor, count)
        wall_s = time.perf_counter() - start
        runs_file.close()
    return len(specs) / wall_s, cpu_s / wall_s, failed


def busy(loops: int) -> int:
    """A CPU-bound task with no numpy and no I/O."""
    total = 0
    for i in range(loops):
        total += i * i
    return total


def bare_tasks_per_s(pool: ProcessPoolExecutor) -> float:
    """Tasks per second of `busy` on `pool`: what the machine gives that many processes now."""
    start = time.perf_counter()
    list(pool.map(busy, [BUSY_LOOPS] * BUSY_TASKS))
    return BUSY_TASKS / (time.perf_counter() - start)


def in_process_s(spec: RunSpec) -> float:
    """The median wall time of `campaign.execute(spec)` in this process [s]."""
    campaign.execute(spec)  # warm-up
    return statistics.median(campaign.execute(spec)["wall_s"] for _ in range(IN_PROCESS_REPEATS))


def main() -> None:
    specs, _ = campaign.plan([VEHICLE], SCENARIOS, CONTROLLERS, SEEDS, ["off"])
    cells = f"{VEHICLE} × {', '.join(SCENARIOS)} × {', '.join(CONTROLLERS)} × seeds {SEEDS[0]}-{SEEDS[-1]}"
    print(f"bench_campaign: {len(specs)} runs ({cells}) × {ROUNDS} rounds, "
          f"Python {platform.python_version()}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    one_run_s = in_process_s(RunSpec(VEHICLE, "constant", 1, "lqr", "off"))
    with contextlib.ExitStack() as stack:
        address = stack.enter_context(dask_cluster(2))
        executors = {
            "--jobs 1": stack.enter_context(campaign.executor_for(1)),
            "--jobs 2": stack.enter_context(campaign.executor_for(2)),
            "Dask, 2 workers": stack.enter_context(campaign.executor_for(2, address)),
        }
        bare_pools = {jobs: stack.enter_context(ProcessPoolExecutor(jobs)) for jobs in (1, 2)}
        for jobs, pool in bare_pools.items():  # every worker started and warm before the clock runs
            list(pool.map(busy, [1] * jobs))
        warm_up = [RunSpec(VEHICLE, "constant", WARM_UP_SEED + i, "lqr", "off") for i in range(2)]
        for executor in executors.values():
            list(executor.map(campaign.execute, warm_up))
        rates, busy_cpus = {name: [] for name in executors}, {name: [] for name in executors}
        failed = dict.fromkeys(executors, 0)
        bare = []
        for _ in range(ROUNDS):  # interleaved, so a change of the machine's load hits every executor alike
            bare.append(bare_tasks_per_s(bare_pools[2]) / bare_tasks_per_s(bare_pools[1]))
            for name, executor in executors.items():
                rate, cpus, n_failed = throughput(specs, executor)
                rates[name].append(rate)
                busy_cpus[name].append(cpus)
                failed[name] += n_failed
    median = {name: statistics.median(r) for name, r in rates.items()}
    one = median["--jobs 1"]
    rows = [
        ["in process, one run", f"{one_run_s:.3f} s", f"{1 / one_run_s:.2f}", "", "", "", ""],
        ["bare CPU task, 2 processes (baseline)", "", "", f"{statistics.median(bare):.2f}", "", "", ""],
    ]
    for name, rate in median.items():
        target = "" if name == "--jobs 1" else f"≥ {TARGET_SPEEDUP}"
        cpus = f"{statistics.median(busy_cpus[name]):.2f}"
        rows.append([name, "", f"{rate:.2f}", f"{rate / one:.2f}", target, cpus, str(failed[name])])
    header = ["executor", "wall per run", "runs/s (median)", "× --jobs 1", "target", "CPUs busy", "failed"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print(f"load average {os.getloadavg()[0]:.1f} after. Baseline: what two processes gain on a bare CPU "
          "task at the time, the most any executor can; CPUs busy: the runs' CPU time over the wall time")


if __name__ == "__main__":
    main()
