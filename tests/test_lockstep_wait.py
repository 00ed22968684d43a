"""The lockstep's choice between polling and blocking (`sim.wire.lockstep_wait.PollBudget`), on synthetic
waits."""

from sim.wire.lockstep_wait import (
    CROWD_CHECK_EVERY,
    FAST_STEPS_S,
    MAX_POLL_GAP,
    POLL_MAX_S,
    PollBudget,
    runnable_tasks,
)

STEP_S = 0.001  # waits start this far apart: a fast lockstep


def idle_queue() -> int:
    return 2  # the run queue of an idle 2-core machine: the two sides of the lockstep


def simulate(budget: PollBudget, waits: int, answer_s: float, wake_s: float) -> list[bool]:
    """Run `waits` waits whose datagram comes answer_s after the start; a blocking wait (or a poll that has
    run out) sees it wake_s later. Whether each wait polled."""
    polled, now_s = [], 0.0
    for _ in range(waits):
        poll_until_s = budget.start(now_s)
        poll = poll_until_s > now_s
        arrival_s = now_s + answer_s
        budget.end(arrival_s if poll and arrival_s <= poll_until_s else arrival_s + wake_s)
        polled.append(poll)
        now_s += STEP_S
    return polled


def test_polls_while_polling_catches_the_answer_sooner():
    """Idle machine: the answer comes in 100 µs, a wake-up costs 60 µs more: nearly every wait polls, and the
    polls catch."""
    budget = PollBudget(runnable=idle_queue)
    polled = simulate(budget, 2000, answer_s=100e-6, wake_s=60e-6)
    assert sum(polled[100:]) > 0.9 * len(polled[100:])
    assert budget.catches > 0.95 * budget.polls


def test_blocks_while_polls_miss():
    """Busy machine: the answer takes 3 ms, beyond any poll: polls become rare, at most one per
    MAX_POLL_GAP waits once the gap has grown."""
    budget = PollBudget(runnable=idle_queue)
    polled = simulate(budget, 4000, answer_s=0.003, wake_s=50e-6)
    assert 3 * POLL_MAX_S < 0.003 + 50e-6
    assert budget.catches == 0
    assert sum(polled[2000:]) <= 2000 // MAX_POLL_GAP + 1


def test_never_polls_when_disabled_or_paced():
    disabled = PollBudget(enabled=False, runnable=idle_queue)
    assert not any(simulate(disabled, 100, answer_s=100e-6, wake_s=60e-6))
    budget, now_s = PollBudget(runnable=idle_queue), 0.0
    for _ in range(100):  # waits starting 20 ms apart: a real-time run
        assert budget.start(now_s) == now_s
        budget.end(now_s + 100e-6)
        now_s += 4 * FAST_STEPS_S


def test_a_preempted_poll_hands_the_core_back():
    """Polls that win on time but keep losing the core (another process wants it) stop: blocking wins, and
    polling is only tried again, ever more rarely, while it is preempted; once polls run undisturbed, polling
    wins again from a fresh mean."""
    preemptions = [0]
    budget = PollBudget(preemptions=lambda: preemptions[0], runnable=idle_queue)
    polled, now_s = [], 0.0
    for k in range(4000):
        poll_until_s = budget.start(now_s)
        poll = poll_until_s > now_s
        if poll and k < 2000:
            preemptions[0] += 1  # the scheduler ran someone else during this poll
        arrival_s = now_s + 100e-6
        budget.end(arrival_s if poll else arrival_s + 60e-6)  # polls would catch, 60 µs sooner
        polled.append(poll)
        now_s += STEP_S
    assert sum(polled[1000:2000]) <= 1000 // 64 and budget.preempted == sum(polled[:2000])
    assert sum(polled[3000:]) > 0.9 * 1000


def test_a_run_queue_longer_than_the_cores_stops_polling_until_it_shortens():
    """Beside a busy process (3 runnable tasks on 2 cores) no wait polls, though polls would win on time;
    once the queue is back to the lockstep's two, polling resumes (checked every CROWD_CHECK_EVERY waits)."""
    runnable = [3]
    budget = PollBudget(runnable=lambda: runnable[0], cores=2)
    crowded = simulate(budget, 1000, answer_s=100e-6, wake_s=60e-6)
    runnable[0] = 2
    idle = simulate(budget, 1000, answer_s=100e-6, wake_s=60e-6)
    assert not any(crowded)
    assert sum(idle[CROWD_CHECK_EVERY + 100 :]) > 0.9 * len(idle[CROWD_CHECK_EVERY + 100 :])


def test_the_run_queue_is_read_from_the_kernel():
    assert runnable_tasks() >= 1  # this test is running
