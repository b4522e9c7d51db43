"""A flight's solver steps as the ground station tallies them: shares, missed steps, solve times."""

from __future__ import annotations

import math

import pytest

from flightkit.solves import SolveBatch, SolveReport
from gcs.solve_stats import SOLVE_COLUMNS, FlightSolves


def step(active: tuple[str, ...] = (), answered: bool = True, solve_ms: float = 0.2) -> SolveReport:
    return SolveReport(0, 3, solve_ms * 1e-3, 5, active, answered)


def test_shares_are_of_the_steps_heard_and_a_gap_in_the_index_is_counted_missed() -> None:
    tally = FlightSolves()
    assert all(math.isnan(v) for v in tally.columns().values()) and set(tally.columns()) == set(SOLVE_COLUMNS)
    # GIVEN 10 steps (rate active in 4, motor in 1, one without an answer and no solve), then, after 5
    # steps not heard, 10 more with rate active
    first = [step(("rate",))] * 3 + [step(("rate", "motor"))] + [step()] * 5
    first.append(step(answered=False, solve_ms=0))
    tally.take(SolveBatch(100, tuple(first)))
    tally.take(SolveBatch(115, tuple(step(("rate",), solve_ms=1.0) for _ in range(10))))
    c = tally.columns()
    # THEN
    assert (c["mpc_solves"], c["mpc_solves_missed"]) == (20, 5)
    assert c["mpc_active_share_rate"] == pytest.approx(14 / 20)
    assert c["mpc_active_share_motor"] == pytest.approx(1 / 20) and c["mpc_active_share_tilt"] == 0.0
    assert c["mpc_fallback_share"] == pytest.approx(1 / 20)
    # the solve times: 9 of 0.2 ms and 10 of 1 ms (the step without a solve is not counted)
    assert c["mpc_solve_p50_ms"] == pytest.approx(1.0) and c["mpc_solve_p99_ms"] == pytest.approx(1.0)
    # AND a message heard late does not count as missed
    tally.take(SolveBatch(110, (step(),)))
    assert tally.columns()["mpc_solves_missed"] == 5
