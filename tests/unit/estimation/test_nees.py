"""Seeded Monte Carlo: the filter's covariance matches its actual errors (NEES in chi-square bounds)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from autopilot.estimation import EkfConfig, NavigationEkf
from autopilot.estimation.errorstate import ATT, POS, VEL
from tests.unit.estimation.simulation import attitude_errors_rad, run, simulate, waypoint_flight

RUNS = 30
DURATION_S = 16.0
SETTLED_S = 2.0  # alignment and the first GPS fix are over


def _nees(errors: np.ndarray, cov: np.ndarray) -> np.ndarray:
    return np.einsum("ni,ni->n", errors, np.linalg.solve(cov, errors[..., None])[..., 0])


@pytest.fixture(scope="module")
def nees_runs() -> dict[str, np.ndarray]:
    """NEES (runs × recorded ticks) of position, velocity and attitude over RUNS seeded flights."""
    flight = waypoint_flight([(0, 0, 0), (0, 0, -3), (6, 4, -3), (0, 0, -3)], [3.0, 5.0, 5.0], 2.0)
    out: dict[str, list[np.ndarray]] = {"position": [], "velocity": [], "attitude": []}
    for seed in range(RUNS):
        log = simulate(flight, DURATION_S, seed=1000 + seed)
        est = run(NavigationEkf(EkfConfig()), log, record_every=25)
        truth = log.truth
        settled = est.tick * 4e-3 > SETTLED_S
        errors = {
            "position": (est.pos_ned_m - truth.pos_ned_m[est.tick], POS),
            "velocity": (est.vel_ned_mps - truth.vel_ned_mps[est.tick], VEL),
            "attitude": (attitude_errors_rad(truth, est), ATT),
        }
        for name, (err, block) in errors.items():
            out[name].append(_nees(err[settled], est.covariance[settled][:, block, block]))
    return {name: np.array(v) for name, v in out.items()}


@pytest.mark.parametrize("quantity", ["position", "velocity", "attitude"])
def test_average_nees_inside_95_percent_chi_square_bounds(
    nees_runs: dict[str, np.ndarray], quantity: str
) -> None:
    nees = nees_runs[quantity]
    runs, dof = nees.shape[0], 3
    low, high = chi2.ppf([0.025, 0.975], runs * dof) / runs
    anees = nees.mean(axis=0)  # average over runs at each recorded time
    inside = np.mean((anees >= low) & (anees <= high))
    # a consistent filter has ~95 % of the times inside (errors are correlated in time, so the share
    # varies from one seed set to the next: 80 % is the bar); its time-averaged ANEES is near dof
    assert inside >= 0.8, f"{quantity}: {inside:.0%} inside [{low:.2f}, {high:.2f}]"
    assert low <= anees.mean() <= high
