"""The solve log: a controller whose counts moved made one step, reported from its last solve."""

from __future__ import annotations

from autopilot.control.interface import ControllerDiagnostics, SolverStats
from autopilot.solve_log import QUEUE_STEPS, SolveLog


def diag(
    name: str, solves: int, failures: int, fallbacks: int, active: tuple[str, ...] = ()
) -> ControllerDiagnostics:
    stats = SolverStats(solves, failures, 2e-4, 12, "solved", active)
    return ControllerDiagnostics(name, stats, fallbacks, False)


PID = ControllerDiagnostics("pid", None, 0, False)


def test_each_step_is_reported_once_with_its_answer_and_the_index_counts_every_step() -> None:
    log = SolveLog()
    # a solved step with the tilt bound active, a failed solve, a refused input (no solve), no step
    log.note(20_000, (PID, diag("mpc", 1, 0, 0, ("tilt",))))
    log.note(40_000, (PID, diag("mpc", 2, 1, 1)))
    log.note(60_000, (PID, diag("mpc", 2, 1, 2)))
    log.note(80_000, (PID, diag("mpc", 2, 1, 2)))
    reports, first = log.take()
    assert first == 0
    assert [(r.time_us, r.ctrl_type, r.active, r.answered) for r in reports] == [
        (20_000, 1, ("tilt",), True), (40_000, 1, (), False), (60_000, 1, (), False)
    ]
    assert [(r.solve_time_s, r.iterations) for r in reports] == [(2e-4, 12), (2e-4, 12), (0.0, 0)]
    # AND taken steps are gone; the next ones carry on the index
    log.note(100_000, (PID, diag("mpc", 3, 1, 2)))
    reports, first = log.take()
    assert (len(reports), first) == (1, 3)


def test_without_anyone_taking_them_only_the_newest_steps_are_kept() -> None:
    log = SolveLog()
    for k in range(1, QUEUE_STEPS + 11):
        log.note(4000 * k, (PID, diag("mpc", k, 0, 0)))
    reports, first = log.take()
    assert (len(reports), first, reports[0].time_us) == (QUEUE_STEPS, 10, 4000 * 11)
