"""The online solvers' steps since telemetry last took them, as :class:`flightkit.solves.SolveReport`.

The flight core hands :meth:`SolveLog.note` the controllers' diagnostics after every control step that
may have changed them (each position step, each vehicle-level step of a controller of its own); a
controller whose counts moved (solves, failures or fallbacks) made one step, reported from its last
solve: time, iterations and the kinds active, and whether its answer was flown (its fallback count did
not move). Telemetry takes the steps (:meth:`SolveLog.take`) for DEBUG_FLOAT_ARRAY ``MPC_SOLVES``. The
queue is bounded (:data:`QUEUE_STEPS`; with nobody taking them the oldest go), and every step has an
index in the count since start, so a station can tell what it missed.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

from autopilot.control.interface import ControllerDiagnostics
from flightkit.solves import SolveReport

QUEUE_STEPS = 1000
"""Steps kept for telemetry: 4 s of a 250 Hz solver."""


def _counts(d: ControllerDiagnostics) -> tuple[int, int, int]:
    solver = d.solver
    return (0, 0, d.fallbacks) if solver is None else (solver.solves, solver.failures, d.fallbacks)


class SolveLog:
    """Steps of the online solvers, in order, until taken."""

    def __init__(self) -> None:
        self._counts: dict[int, tuple[int, int, int]] = {}  # by CTRL_TYPE: solves, failures, fallbacks
        self._queue: deque[SolveReport] = deque(maxlen=QUEUE_STEPS)
        self.steps = 0
        """Steps noted since start (the index the next one gets)."""

    def note(self, time_us: int, diagnostics: Sequence[ControllerDiagnostics]) -> None:
        """Every controller's diagnostics (totals since start, in CTRL_TYPE order) after a step at
        simulated ``time_us``."""
        for ctrl_type, d in enumerate(diagnostics):
            counts = _counts(d)
            before, self._counts[ctrl_type] = self._counts.get(ctrl_type, (0, 0, 0)), counts
            if counts == before or d.solver is None:
                continue
            solved = counts[0] > before[0]
            answered = counts[2] == before[2]
            stats = d.solver
            self._queue.append(
                SolveReport(
                    time_us,
                    ctrl_type,
                    stats.last_solve_time_s if solved else 0.0,
                    stats.last_iterations if solved else 0,
                    stats.active_constraints if answered else (),
                    answered,
                )
            )
            self.steps += 1

    def take(self) -> tuple[list[SolveReport], int]:
        """The steps not taken yet, and the index of the first of them."""
        reports = list(self._queue)
        self._queue.clear()
        return reports, self.steps - len(reports)
