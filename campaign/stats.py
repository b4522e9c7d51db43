"""Statistics over a campaign's rows: per-controller summaries, paired per-seed ratios with bootstrap
confidence intervals (``scipy.stats.bootstrap``), and pass rates of the paper's claims.

Only ``ok`` rows count. The flights of one seed are paired: every controller met the same noise,
gusts and drawn conditions from the same instant, so the ratio is taken seed by seed.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import bootstrap

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 9999
MIN_BOOTSTRAP_N = 3
"""Fewer samples give no interval: resampling two values says nothing."""
BOOTSTRAP_SEED = 0
"""The bootstrap's own generator: the same rows give the same interval."""

Rows = list[dict[str, Any]]


@dataclass(frozen=True)
class Summary:
    """Mean, sample std, min, max of a metric over flights; ``n`` of ``of`` flights had a value."""

    mean: float
    std: float
    low: float
    high: float
    n: int
    of: int


@dataclass(frozen=True)
class Ratio:
    """Mean of the per-seed ratios A/B with its bootstrap interval (None where n is too small)."""

    mean: float
    ci_low: float | None
    ci_high: float | None
    n: int
    below_one: int  # seeds where A < B


@dataclass(frozen=True)
class FlightClaim:
    """A claim each flight meets or not: ``metric <= limit``."""

    text: str
    metric: str
    limit: float


@dataclass(frozen=True)
class PairedClaim:
    """A claim of one controller over another, seed by seed: A's ``metric`` below B's."""

    text: str
    metric: str


FLIGHT_CLAIMS = (
    FlightClaim("altitude reached within 4 s (rise to 95 %)", "takeoff_rise_time_s", 4.0),
    FlightClaim("stable by 5 s (inside ±2 %)", "takeoff_settling_time_2pct_s", 5.0),
)
PAIRED_CLAIMS = (
    PairedClaim("lower steady-state error: straight-leg cross-track RMSE, estimate",
                "est_cross_track_straight_rmse_m"),
    PairedClaim("lower steady-state error: straight-leg cross-track RMSE, truth",
                "cross_track_straight_rmse_m"),
    PairedClaim("lower altitude error on the legs (truth)", "alt_legs_rmse_m"),
    PairedClaim("faster convergence: takeoff settling ±2 %", "takeoff_settling_time_2pct_s"),
)
"""The paper's claims, as the summary.json metrics measure them (docs/results.md)."""


def ok_rows(rows: Iterable[dict[str, Any]]) -> Rows:
    """The rows of flights that succeeded."""
    return [r for r in rows if r.get("status") == "ok"]


def values(rows: Rows, metric: str) -> np.ndarray:
    """The finite values of ``metric`` over ``rows``."""
    vals = [r.get(metric) for r in rows]
    return np.array([v for v in vals if isinstance(v, int | float) and math.isfinite(v)], dtype=float)


def summarize(rows: Rows, metric: str) -> Summary | None:
    """``metric`` over the ok ``rows``; None if no flight has it."""
    ok = ok_rows(rows)
    v = values(ok, metric)
    if v.size == 0:
        return None
    std = float(v.std(ddof=1)) if v.size > 1 else 0.0
    return Summary(float(v.mean()), std, float(v.min()), float(v.max()), int(v.size), len(ok))


def by_seed(rows: Rows, metric: str) -> dict[int, float]:
    """{seed: value} of ``metric`` over the ok ``rows`` that have it."""
    out = {}
    for r in ok_rows(rows):
        v = r.get(metric)
        if isinstance(v, int | float) and math.isfinite(v):
            out[int(r["seed"])] = float(v)
    return out


def mean_ci(samples: np.ndarray) -> tuple[float | None, float | None]:
    """The 95 % bootstrap interval of the mean of ``samples`` (BCa, else percentile; None below
    MIN_BOOTSTRAP_N samples or if all are equal)."""
    if samples.size < MIN_BOOTSTRAP_N or np.ptp(samples) == 0.0:
        return None, None
    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = bootstrap(
                (samples,), np.mean, confidence_level=CONFIDENCE, n_resamples=BOOTSTRAP_RESAMPLES,
                method=method, rng=np.random.default_rng(BOOTSTRAP_SEED),
            )
        low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
        if math.isfinite(low) and math.isfinite(high):
            return low, high
    return None, None


def paired_ratio(rows_a: Rows, rows_b: Rows, metric: str) -> Ratio | None:
    """A/B of ``metric`` seed by seed over the seeds both flew (B ≠ 0); None if there is none."""
    a, b = by_seed(rows_a, metric), by_seed(rows_b, metric)
    seeds = sorted(s for s in a if s in b and b[s] != 0.0)
    if not seeds:
        return None
    ratios = np.array([a[s] / b[s] for s in seeds])
    low, high = mean_ci(ratios)
    return Ratio(float(ratios.mean()), low, high, len(seeds), int(sum(a[s] < b[s] for s in seeds)))


def flight_pass_rate(rows: Rows, claim: FlightClaim) -> tuple[int, int]:
    """(flights meeting ``claim``, ok flights)."""
    ok = ok_rows(rows)
    met = sum(1 for r in ok if isinstance(v := r.get(claim.metric), int | float) and v <= claim.limit)
    return met, len(ok)
