"""`python -m autopilot` with a controller that raises at every step (tests/test_failsafes.py): the fault a
bug or an unstable tuning would raise, made certain, in the real process on the real links. The controllers
pass their construction check (they are only wrapped where the core steps them)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from autopilot import __main__ as autopilot_main
from autopilot.bumpless import BumplessController


def raising_step(self, time_usec, x12, x_ref):
    raise FloatingPointError("the test's controller")


BumplessController.step = raising_step
sys.exit(autopilot_main.main())
