"""How each side of a fast lockstep waits for the next datagram: poll while a core is free, else block.

A blocking wait pays a wake-up when the datagram comes (40-60 µs a side on an idle virtual machine, as much
as a plant step, and more on a busy one); polling catches the datagram within a few µs but keeps a core
busy, which on a busy machine is the core the peer needs: with both sides polling for 2 ms beside one busy
process, the scheduler preempted whoever computed and the other polled through the time slice, and the
lockstep lost 90 % of its rate. So each side measures, as it runs, whether a poll can pay:

* No poll while the machine's run queue is longer than its cores (`runnable_tasks`, the kernel's count of
  tasks that are running or want to, read every CROWD_CHECK_EVERY waits; the two sides of the lockstep count
  in it): a poll would hold a core another task is waiting for.
* A poll lasts at most POLL_FACTOR times the usual time a poll took to catch the datagram plus
  POLL_MARGIN_S (never longer than POLL_MAX_S), then the wait blocks: a peer that has not answered by then is
  not running.
* A poll that missed (it ran out) or during which the scheduler took the core away (the thread's involuntary
  context switches went up: another task wanted that core, maybe the peer) backs off: the next wait blocks,
  and after each further such poll twice as many do, up to MAX_POLL_GAP; a poll that catches the datagram
  undisturbed ends the back-off.
* Only in a fast lockstep (waits starting less than FAST_STEPS_S apart): paced runs always block.

An earlier version chose by running means of each way's waits, exploring the other way now and then; the
means swung with every preemption and the peer's own choice, and it blocked about half the waits of an idle
machine. Polling whenever a core is free ran 1.2 times as many closed-loop steps idle (median of 8 alternated
pairs, bluerov2-heavy) and as many beside busy processes (docs/sitl.md, "Cost of a step").

Timing only: what a side computes never depends on how it waited.
"""

import os
import resource

FAST_STEPS_S = 0.005
POLL_MAX_S = 0.0005
POLL_FACTOR = 2.0
POLL_MARGIN_S = 50e-6
MAX_POLL_GAP = 1024  # the longest back-off, in waits
SMOOTHING = 0.1  # weight of the newest catch in the running mean of the time a poll took
CROWD_CHECK_EVERY = 8  # waits between two looks at the run queue (a look costs about a µs)


def _mean(mean_s: float | None, sample_s: float) -> float:
    return sample_s if mean_s is None else mean_s + SMOOTHING * (sample_s - mean_s)


def thread_preemptions() -> int:
    """How often the scheduler has taken the calling thread's core while it could have run on."""
    return resource.getrusage(getattr(resource, "RUSAGE_THREAD", resource.RUSAGE_SELF)).ru_nivcsw


def _open_loadavg() -> int | None:
    try:
        return os.open("/proc/loadavg", os.O_RDONLY)
    except OSError:  # not Linux: the run queue is not known, and never counts as crowded
        return None


_LOADAVG = _open_loadavg()


def runnable_tasks() -> int:
    """How many tasks on this machine run or are waiting to run now (Linux's /proc/loadavg, its fourth
    field's first number; 0 where it cannot be read)."""
    if _LOADAVG is None:
        return 0
    try:
        return int(os.pread(_LOADAVG, 128, 0).split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        return 0


def machine_cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class PollBudget:
    """One side's waits: `start` one (until when to poll), `end` it when the awaited datagram is in.

    enabled False: never poll (the blocking-only lockstep, `--no-poll`). preemptions: the count of the
    waiting thread's preemptions (`thread_preemptions`), runnable: the machine's runnable tasks
    (`runnable_tasks`), cores: how many the run queue may hold before it is crowded (`machine_cores`);
    tests give their own.
    """

    def __init__(
        self, enabled: bool = True, preemptions=thread_preemptions, runnable=runnable_tasks, cores=None
    ):
        self.enabled = enabled
        self._preemptions = preemptions
        self._runnable, self._cores = runnable, machine_cores() if cores is None else cores
        # waits that polled, those whose datagram came while polling, and those that lost the core
        self.polls = self.catches = self.preempted = 0
        self._waits = 0
        self._crowded = False  # the run queue at the last look was longer than the cores
        self._preemptions_at = 0  # the count when the current poll started
        self._catch_s: float | None = None  # mean time a poll took to catch the datagram
        self._started_s: float | None = None
        self._poll_s: float | None = None  # how long the current wait polls (None: it does not)
        self._blocks_left = 0  # waits of the current back-off still to block
        self._back_off = 1  # the next back-off's length, in waits

    def start(self, now_s: float) -> float:
        """A wait starts at now_s (monotonic s): until when to poll before blocking (now_s: do not poll)."""
        fast = self._started_s is not None and now_s - self._started_s < FAST_STEPS_S
        self._started_s, self._poll_s = now_s, None
        if not (self.enabled and fast):
            return now_s
        self._waits += 1
        if self._waits % CROWD_CHECK_EVERY == 1:
            self._crowded = self._runnable() > self._cores
        if self._crowded:
            return now_s
        if self._blocks_left > 0:
            self._blocks_left -= 1
            return now_s
        catch_s = self._catch_s
        self._poll_s = (
            POLL_MAX_S if catch_s is None else min(POLL_FACTOR * catch_s + POLL_MARGIN_S, POLL_MAX_S)
        )
        self.polls += 1
        self._preemptions_at = self._preemptions()
        return now_s + self._poll_s

    def end(self, now_s: float) -> None:
        """The awaited datagram arrived at now_s (monotonic s)."""
        poll_s = self._poll_s
        if poll_s is None:
            return
        self._poll_s = None
        wait_s = now_s - self._started_s
        preempted = self._preemptions() > self._preemptions_at
        self.preempted += preempted
        if wait_s <= poll_s and not preempted:
            self.catches += 1
            self._catch_s = _mean(self._catch_s, wait_s)
            self._back_off = 1
            return
        self._blocks_left = self._back_off
        self._back_off = min(2 * self._back_off, MAX_POLL_GAP)
