"""A flight's online-solver steps, as heard in DEBUG_FLOAT_ARRAY ``MPC_SOLVES`` (:mod:`flightkit.solves`).

:class:`FlightSolves` takes every decoded batch and keeps, over the steps heard so far: how many, how
many the autopilot counted between them that did not arrive, the share of steps with each kind of
constraint active, the share without an answer (the fallback flew them), and the median and 99th
percentile of the solve time over the steps that ran a solve. ``telemetry.csv`` carries them as
:data:`SOLVE_COLUMNS` (NaN until the first step), so its last row holds the flight's figures.
"""

from __future__ import annotations

import math

import numpy as np

from flightkit.solves import CONSTRAINT_KINDS, INDEX_MODULUS, SolveBatch

SHARE_COLUMNS = {kind: f"mpc_active_share_{kind}" for kind in CONSTRAINT_KINDS}
"""Constraint kind -> the column with the share of solver steps in which it was active."""
SOLVE_COLUMNS = (
    "mpc_solves",
    "mpc_solves_missed",
    *SHARE_COLUMNS.values(),
    "mpc_fallback_share",
    "mpc_solve_p50_ms",
    "mpc_solve_p99_ms",
)
"""The columns :meth:`FlightSolves.columns` fills."""


class FlightSolves:
    """Running figures of the solver steps heard (see the module docstring)."""

    def __init__(self) -> None:
        self.steps = 0
        self.missed = 0
        self._active = dict.fromkeys(CONSTRAINT_KINDS, 0)
        self._unanswered = 0
        self._solve_ms: list[float] = []
        self._next_index: int | None = None

    def take(self, batch: SolveBatch) -> None:
        """One decoded message's steps; a gap in the step index counts as missed steps."""
        if self._next_index is not None:
            gap = (batch.first_index - self._next_index) % INDEX_MODULUS
            self.missed += gap if gap < INDEX_MODULUS // 2 else 0  # else: a late or repeated message
        self._next_index = (batch.first_index + len(batch.reports)) % INDEX_MODULUS
        for report in batch.reports:
            self.steps += 1
            for kind in report.active:
                self._active[kind] += 1
            self._unanswered += not report.answered
            if report.solve_time_s > 0.0:
                self._solve_ms.append(report.solve_time_s * 1e3)

    def columns(self) -> dict[str, float]:
        """The :data:`SOLVE_COLUMNS` values now (NaN before the first step)."""
        steps = self.steps
        if steps == 0:
            return dict.fromkeys(SOLVE_COLUMNS, math.nan)
        out = {"mpc_solves": float(steps), "mpc_solves_missed": float(self.missed)}
        out |= {SHARE_COLUMNS[kind]: count / steps for kind, count in self._active.items()}
        out["mpc_fallback_share"] = self._unanswered / steps
        times = self._solve_ms
        p50, p99 = np.percentile(times, (50, 99)) if times else (math.nan, math.nan)
        return out | {"mpc_solve_p50_ms": float(p50), "mpc_solve_p99_ms": float(p99)}
