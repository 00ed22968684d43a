"""How each side of a fast lockstep waits for the other's next datagram: poll, or block, by measurement.

A blocking wait pays a wake-up when the datagram comes (40-60 µs a side on an idle virtual machine, as much
as a plant step, and more on a busy one); polling catches the datagram within a few µs but keeps a core
busy, which on a busy machine is the core the peer needs: with both sides polling for 2 ms beside one busy
process, the scheduler preempted whoever computed and the other polled through the time slice, and the
lockstep lost 90 % of its rate. Which one is faster depends on the machine's load of the moment, so each side
measures it as it runs:

* It keeps a running mean of its waits (from the start of a wait to the awaited datagram) for each way of
  waiting, and polls when polling's is lower by at least MIN_GAIN_S. Now and then it waits the other way, so
  both means follow the load: while polling wins, every EXPLORE_EVERY-th wait blocks (that costs one
  wake-up); while blocking wins, a wait polls after EXPLORE_EVERY waits, then after twice as many each time
  blocking still wins, up to MAX_POLL_GAP (a poll on a busy machine can cost a whole time slice: a polling
  process is not woken when its datagram comes, it waits for its turn).
* A polling wait polls for at most POLL_FACTOR times the usual time a poll took to catch the datagram plus
  POLL_MARGIN_S (never longer than POLL_MAX_S), then blocks: a peer that has not answered by then is not
  running, and the miss counts in polling's mean.
* A poll during which the scheduler took the core away (the thread's involuntary context switches went up)
  counts as lost whatever it waited: another process wanted that core, maybe the peer, and measured waits
  cannot show that cost (a side that polls uses up its scheduler credit, so its blocking waits then wake
  late and make polling look better than it is). Blocking wins from there; polling is tried again on the
  schedule above, and its mean starts afresh from the first poll nobody preempted.
* No poll while the machine's run queue is longer than its cores (`runnable_tasks`, the kernel's count of
  tasks that are running or want to, read every CROWD_CHECK_EVERY waits; the two sides of the lockstep count
  in it): a poll then holds a core another task is waiting for, and beside one busy process on two cores
  polls that the means still favoured cost the lockstep half its rate against blocking alone.
* Only in a fast lockstep (waits starting less than FAST_STEPS_S apart): paced runs always block.

Timing only: what a side computes never depends on how it waited (docs/sitl.md, "Cost of a step").
"""

import os
import resource

FAST_STEPS_S = 0.005
POLL_MAX_S = 0.0005
POLL_FACTOR = 2.0
POLL_MARGIN_S = 50e-6
EXPLORE_EVERY = 16
MAX_POLL_GAP = 1024
MIN_GAIN_S = 10e-6  # polling wins only by this much: less is noise, and a polling core is taken from others
SMOOTHING = 0.1  # weight of the newest wait in the running means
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
        self._crowded = False  # the run queue at the last look was longer than the cores
        # waits that polled, those whose datagram came while polling, and those that lost the core
        self.polls = self.catches = self.preempted = 0
        self._preemptions_at = 0  # the count when the current poll started
        self._fresh = False  # polling's mean restarts with the next poll nobody preempts
        self._wait_s: dict[bool, float | None] = {True: None, False: None}  # mean wait, polling or not
        self._catch_s: float | None = None  # mean time a poll took to catch the datagram
        self._started_s: float | None = None
        self._poll_s: float | None = None  # how long the current wait polls (None: a blocking wait)
        self._waits = 0
        self._until_explore = EXPLORE_EVERY  # waits until the next one goes the other way
        self._poll_gap = EXPLORE_EVERY  # waits between polls while blocking wins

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
            return now_s  # not measured: a crowded machine's blocking waits say nothing of an idle one's
        polling, blocking = self._wait_s[True], self._wait_s[False]
        if polling is None or blocking is None:  # try both first
            poll = self._waits % 2 == 1
        else:
            poll = polling + MIN_GAIN_S < blocking
            if poll:
                self._poll_gap = EXPLORE_EVERY
            self._until_explore -= 1
            if self._until_explore <= 0:
                self._until_explore = EXPLORE_EVERY if poll else self._poll_gap
                if not poll:
                    self._poll_gap = min(2 * self._poll_gap, MAX_POLL_GAP)
                poll = not poll
        if not poll:
            self._poll_s = 0.0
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
        polled = poll_s > 0
        if polled and self._preemptions() > self._preemptions_at:
            self.preempted += 1
            blocking_s = self._wait_s[False]
            lost_s = None if blocking_s is None else max(self._wait_s[True] or 0.0, blocking_s + MIN_GAIN_S)
            self._wait_s[True] = lost_s
            self._fresh = True
            return
        if polled and self._fresh:
            self._wait_s[True], self._fresh = None, False
        self._wait_s[polled] = _mean(self._wait_s[polled], wait_s)
        if polled and wait_s <= poll_s:
            self.catches += 1
            self._catch_s = _mean(self._catch_s, wait_s)
