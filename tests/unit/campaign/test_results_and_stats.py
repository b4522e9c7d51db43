"""The results table survives crashes and reruns; the report's statistics pair flights by seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from campaign.flights import plan
from campaign.results import TABLE, Results, flight_row
from campaign.spec import parse_spec
from campaign.stats import mean_ci, paired_ratio, summarize

SPEC = ('name = "t"\ncontrollers = ["mpc", "pid"]\nseeds = [0, 1]\n'
        '[[conditions]]\nname = "heavy"\nsitl = { mass_scale = 1.2 }\n')


def _row(flight, status: str = "ok", rmse: float | None = 0.05):  # type: ignore[no-untyped-def]
    summary = {"sim_duration_s": 30.0, "metrics": {"cross_track_straight_rmse_m": rmse}}
    reason = "" if status == "ok" else "boom"
    return flight_row(flight, status, reason, 7.5, "tcp://w1", summary, str(flight.run_path))


def test_rows_land_in_parts_and_one_table_that_a_new_run_reads_back(tmp_path: Path) -> None:
    flights = plan(parse_spec(SPEC))
    results = Results(tmp_path)
    results.add(_row(flights[0]))
    results.add(_row(flights[1], "failed", None))
    table = pq.read_table(tmp_path / TABLE).to_pylist()
    assert [(r["controller"], r["status"], r["cross_track_straight_rmse_m"]) for r in table] == [
        ("mpc", "ok", 0.05), ("pid", "failed", None)]
    assert table[0]["sitl.mass_scale"] == 1.2 and table[0]["worker"] == "tcp://w1"
    (tmp_path / TABLE).unlink()  # a crash while it was rewritten: the parts still hold every row
    again = Results(tmp_path)
    assert again.is_done(flights[0], retry_failed=False) and again.is_done(flights[1], retry_failed=False)
    assert not again.is_done(flights[1], retry_failed=True)  # --retry-failed flies the failed one again
    assert not again.is_done(flights[2], retry_failed=False)  # no row
    changed = plan(parse_spec(SPEC.replace("1.2", "1.3")))[0]
    assert not again.is_done(changed, retry_failed=False)  # a changed setting flies again
    again.add(_row(changed))
    assert len(Results(tmp_path).rows) == 2  # its row replaced the old one


def test_a_paired_ratio_is_taken_seed_by_seed_over_the_seeds_both_flew() -> None:
    a = [{"status": "ok", "seed": s, "m": v} for s, v in [(0, 1.0), (1, 2.0), (2, 3.0), (3, 9.0)]]
    b = [{"status": "ok", "seed": s, "m": v} for s, v in [(0, 2.0), (1, 2.0), (2, 6.0)]]
    b.append({"status": "failed", "seed": 3, "m": 1.0})  # a failed flight does not count
    r = paired_ratio(a, b, "m")
    assert r is not None and (r.n, r.below_one) == (3, 2)
    assert r.mean == pytest.approx((0.5 + 1.0 + 0.5) / 3)
    assert r.ci_low is not None and r.ci_high is not None and r.ci_low <= r.mean <= r.ci_high
    s = summarize(a, "m")
    assert s is not None and (s.n, s.of, s.mean) == (4, 4, 3.75)


def test_the_bootstrap_interval_covers_the_mean_and_narrows_with_more_seeds() -> None:
    rng = np.random.default_rng(1)
    few, many = rng.normal(0.7, 0.1, 8), rng.normal(0.7, 0.1, 200)
    (lo_f, hi_f), (lo_m, hi_m) = mean_ci(few), mean_ci(many)
    assert lo_f < few.mean() < hi_f and lo_m < 0.7 < hi_m
    assert hi_m - lo_m < hi_f - lo_f
    assert mean_ci(np.array([0.7, 0.7, 0.7])) == (None, None)  # nothing to resample
    assert mean_ci(few) == mean_ci(few)  # the same rows give the same interval
