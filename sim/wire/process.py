"""What each Tidehold process (`tidehold-sim`, `tidehold-autopilot`) does around its main loop."""

import contextlib
import gc
import signal
import sys


@contextlib.contextmanager
def main_loop():
    """The body runs as the process's main loop: until it returns, or Ctrl-C or SIGTERM stops it cleanly.

    Both signals raise KeyboardInterrupt inside the body, even when the process was started with SIGINT
    ignored (a background job); the interrupt ends the body quietly. On leaving, SIGINT is ignored so a second
    Ctrl-C cannot cut the caller's clean stop short. What start-up made (dialects, numpy, zenoh) is frozen out
    of the garbage collector first, so its pauses stay short.
    """
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.default_int_handler)
    gc.collect()
    gc.freeze()
    try:
        yield
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_main(prog: str, run, args) -> int:
    """`run(args)`; Ctrl-C during start-up (before `main_loop`) ends it as quietly as afterwards: exit 130."""
    try:
        return run(args)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted during start-up", file=sys.stderr)
        return 130
