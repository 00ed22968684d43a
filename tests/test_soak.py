"""Ten minutes of sim time (30,000 steps of bluerov2-heavy at 50 Hz, lockstep at full speed, in a steady
current; about 50 s of wall time on a shared 2-core machine): the processes' memory does not grow by 10 MB and
the hover holds (LQR has no integral action: a steady offset of a few cm against the current, which must not
move). benchmarks/bench_soak.py runs the same for up to 24 h of sim time and reports the step rate too (on a
shared machine the rate moves with the other load, so it is not asserted here)."""

import pytest
from soak_support import soak

pytestmark = pytest.mark.slow


def test_ten_minutes_of_sim_time_hold_the_hover_without_growing(tmp_path):
    r = soak(tmp_path, 600.0, timeout_s=280.0)  # inside pytest's 300 s
    _, early_autopilot_kb, early_sim_kb = r.window(first=True)
    _, late_autopilot_kb, late_sim_kb = r.window(first=False)
    assert late_autopilot_kb - early_autopilot_kb < 10_000 and late_sim_kb - early_sim_kb < 10_000
    assert r.max_error_late_m < 0.15 and r.max_error_late_m - r.final_error_m < 0.005  # held, and steady
