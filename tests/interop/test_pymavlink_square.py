"""A plain pymavlink ground station flies the nominal square with the LQR (CTRL_TYPE 2) and with the
attitude MPC (CTRL_TYPE 3), and holds them to issue 12's targets.

The client is :class:`bench.outside_client.OutsideClient` (pymavlink only, nothing of this project's
``gcs``): it sets CTRL_TYPE, uploads the square (10 m, 5 m up, 2 m/s) around HOME_POSITION, arms at
vehicle time 19 s and sends MISSION_START at once (no MIS_LAUNCH_GRID: the climb starts at the
command). It is measured from what it heard, as ``bench/bench_altitude.py`` measures:

- truth: the relayed HIL_STATE_QUATERNION around the truth at arming (the true takeoff point);
- the estimate: LOCAL_POSITION_NED around the home the square was placed around (HOME_POSITION's
  x/y when the client built it; home moves at arming, the uploaded path does not);
- straight legs: while the current item is a corner (items 2-5) and more than 1.5 m from every corner.

The targets: the flight completes (every corner reached), lands and disarms; straight-leg cross-track
RMSE ≤ 0.08 m on the estimate and ≤ 0.20 m on truth; 95 % of 5 m (truth) within 3.0 s of MISSION_START.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import numpy as np
import pytest

from bench.outside_client import LEG_ITEMS, OutsideClient, SquareSpec, Track, ned
from flightkit.controllers import controller_info
from launcher.stack import Stack
from tests.e2e.live import leftover_processes

pytestmark = [pytest.mark.interop, pytest.mark.timeout(900)]
SQUARE = SquareSpec(10.0, 5.0, 2.0)
SEED = 0
ARM_AT_S = START_AT_S = 19.0  # vehicle time; MISSION_START as soon as armed
CORNER_EXCLUSION_M = 1.5
EST_RMSE_MAX_M, TRUTH_RMSE_MAX_M = 0.08, 0.20
RISE_FRACTION, RISE_MAX_S = 0.95, 3.0


def cross_track_m(points_ne: np.ndarray, corners_ne: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (n, 2) to the closed polyline through ``corners_ne`` (k, 2)."""
    starts, ends = corners_ne[:-1], corners_ne[1:]
    along = ends - starts
    t = np.einsum("nkj,kj->nk", points_ne[:, None, :] - starts, along) / np.einsum("kj,kj->k", along, along)
    nearest = starts + np.clip(t, 0.0, 1.0)[..., None] * along
    return np.linalg.norm(points_ne[:, None, :] - nearest, axis=2).min(axis=1)


def straight_leg_rmse_m(samples: list[tuple[float, float, int]]) -> float:
    """Cross-track RMSE of (north, east, item) samples on the straight legs."""
    corners = np.array(SQUARE.corners_ne_m)
    on_legs = np.array([(n, e) for n, e, item in samples if item in LEG_ITEMS])
    away = np.linalg.norm(on_legs[:, None, :] - corners[None, :-1], axis=2).min(axis=1) > CORNER_EXCLUSION_M
    return float(np.sqrt(np.mean(cross_track_m(on_legs[away], corners) ** 2)))


def rise_time_s(track: Track) -> float:
    """Vehicle time from MISSION_START to the first truth sample 95 % of the way up."""
    assert track.takeoff is not None and track.mission_start_s is not None
    for t_s, lat, lon, alt, _ in track.truth:
        if -ned(lat, lon, alt, track.takeoff)[2] >= RISE_FRACTION * SQUARE.alt_m:
            return t_s - track.mission_start_s
    return math.inf


async def outside_flight(run_dir: Path, ctrl_type: int) -> Track:
    """The client flies the square on a fresh stack."""
    async with Stack(run_dir, seed=SEED) as stack:
        client = OutsideClient(stack.gcs_url, SQUARE)
        try:
            return await asyncio.to_thread(client.fly, ctrl_type, ARM_AT_S, START_AT_S, None)
        finally:
            client.link.close()


@pytest.mark.parametrize("controller", ["lqr", "mpc-att"])
def test_a_pymavlink_client_flies_the_square_within_the_targets(tmp_path: Path, controller: str) -> None:
    # GIVEN a fresh stack WHEN a plain pymavlink client sets CTRL_TYPE and flies the square
    track = asyncio.run(outside_flight(tmp_path / "run", controller_info(controller).ctrl_type))
    assert leftover_processes(tmp_path / "run") == []
    # THEN it reached every corner, landed and disarmed
    assert set(LEG_ITEMS) <= track.reached and track.flown
    assert track.takeoff is not None and track.last_truth is not None and track.mission_home is not None
    assert abs(ned(*track.last_truth, track.takeoff)[2]) < 0.1  # on the ground it took off from
    # AND the straight legs are within the targets, on truth and on the estimate
    truth = [(*ned(lat, lon, alt, track.takeoff)[:2], item) for _, lat, lon, alt, item in track.truth]
    home_n, home_e = track.mission_home[3], track.mission_home[4]
    estimate = [(n - home_n, e - home_e, item) for _, n, e, _, item in track.estimate]
    truth_rmse, est_rmse = straight_leg_rmse_m(truth), straight_leg_rmse_m(estimate)
    assert est_rmse <= EST_RMSE_MAX_M, f"estimate {est_rmse:.4f} m"
    assert truth_rmse <= TRUTH_RMSE_MAX_M, f"truth {truth_rmse:.4f} m"
    # AND it was 95 % of the way up within 3 s of MISSION_START
    assert rise_time_s(track) <= RISE_MAX_S
