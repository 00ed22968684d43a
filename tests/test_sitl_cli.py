"""Bad command lines of the SITL's three commands: a clear message, exit status 2, nothing started."""

import subprocess
import sys

import pytest
from sitl_support import ROOT

BAD = [
    ("sim.launcher", ["--speedup", "0"], "speed-up must be a number > 0"),
    ("sim.launcher", ["--duration", "nan"], "not a finite number > 0"),
    ("sim.launcher", ["--vehicle", "submarine"], "unknown vehicle 'submarine'"),
    ("sim.launcher", ["--scenario", "storm"], "unknown scenario 'storm'"),
    ("sim", ["--resend-ms", "-5"], "not a finite number > 0"),
    ("sim", ["--sensor-noise", "loud"], "invalid choice: 'loud'"),
    ("sim", ["--seed", "-1"], "'-1' is not an integer ≥ 0"),
    ("sim.launcher", ["--sensor-noise", "on"], "invalid choice: 'on'"),
    ("autopilot", ["--target", "1", "2"], "--target takes N E D"),
    ("autopilot", ["--target", "1", "2", "inf"], "--target takes N E D"),
]


@pytest.mark.parametrize(("module", "args", "message"), BAD)
def test_bad_arguments_are_refused_with_a_message(module, args, message):
    done = subprocess.run(
        [sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr
