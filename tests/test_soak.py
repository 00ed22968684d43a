"""Two minutes of sim time (6,000 steps of bluerov2-heavy at 50 Hz, lockstep at full speed, in a steady
current): the processes' memory does not grow by 10 MB, the step rate does not fall, the hover holds (LQR
has no integral action: a steady offset of a few cm against the current, which must not move).
benchmarks/bench_soak.py runs the same for up to 24 h of sim time; the issue's 10 minutes took 3.7 min of wall
time on this shared machine, too long for the suite."""

import pytest
from soak_support import soak

pytestmark = pytest.mark.slow


def test_two_minutes_of_sim_time_hold_the_hover_without_growing(tmp_path):
    r = soak(tmp_path, 120.0, timeout_s=300.0)
    early_rate, early_autopilot_kb, early_sim_kb = r.window(first=True)
    late_rate, late_autopilot_kb, late_sim_kb = r.window(first=False)
    assert late_autopilot_kb - early_autopilot_kb < 10_000 and late_sim_kb - early_sim_kb < 10_000
    assert late_rate > 0.5 * early_rate  # a loaded machine is noisy: a halving would be growth, not noise
    assert r.max_error_late_m < 0.15 and r.max_error_late_m - r.final_error_m < 0.005  # held, and steady
