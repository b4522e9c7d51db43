"""End to end: ``gcs fly-step`` against the real plant and autopilot (started by the launcher, the station
first, as a campaign starts them), a 2 m step north flown by the PID, twice on seed 0.

The step metrics in summary.json are checked against the truth the plant relayed (the tlog's
HIL_STATE_QUATERNION, read here with pymavlink), the reference the controller was given against a
true step, and the second flight against the first.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil

from gcs.csvlog import read_flight_csv
from gcs.plots import STEP_FIGURE, TIME_SERIES_FIGURES
from launcher.stack import Stack
from tests.e2e.live import SINCE_ARMING, leftover_processes, truth_ned_m

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(600)]
SIZE_M, START_AT_S, HOVER_S, HOLD_S = 2.0, 8, 6, 6
STEP_S, LAND_S = START_AT_S + HOVER_S, START_AT_S + HOVER_S + HOLD_S


def fly_step_args(out: Path) -> list[str]:
    return [
        "fly-step", "--axis", "north", "--size", str(SIZE_M), "--hover", str(HOVER_S), "--hold", str(HOLD_S),
        "--controller", "pid", "--seed", "0", "--start-at", str(START_AT_S), "--out", str(out),
        "--timeout", "240",
    ]


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[int, Path]]:
    """The same step flown twice, each on a fresh stack with seed 0."""
    root = tmp_path_factory.mktemp("step")

    async def fly(k: int) -> tuple[int, Path]:
        out = root / f"flight{k}"
        async with Stack(out, controller="pid", seed=0, gcs_args=fly_step_args(out)) as stack:
            return await stack.wait_gcs(), out

    flown = [asyncio.run(fly(k)) for k in range(2)]
    assert leftover_processes(root) == []
    return flown


def summary_of(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text())


def test_the_step_is_flown_at_its_instant_and_every_file_written(flights: list[tuple[int, Path]]) -> None:
    status, out = flights[0]
    summary = summary_of(out)
    assert status == 0, summary["message"]
    assert summary["message"] == "step flown, landed and disarmed"
    step = summary["step"]
    assert (step["axis"], step["size"], step["unit"], step["mode_grid_s"]) == ("north", SIZE_M, "m", 1.0)
    assert (step["step_time_s"], step["land_time_s"]) == (STEP_S, LAND_S)
    assert step["step_acked_vehicle_time_s"] < STEP_S and step["land_acked_vehicle_time_s"] < LAND_S
    for name in ("telemetry.tlog", "telemetry.csv", STEP_FIGURE, *TIME_SERIES_FIGURES):
        assert (out / name).stat().st_size > 0, name
    log = read_flight_csv(out / "telemetry.csv")
    assert log["armed"][-1] == 0 and log["landed_state"][-1] == "ON_GROUND"


def test_the_controller_is_given_a_true_step_of_its_reference(flights: list[tuple[int, Path]]) -> None:
    # the reference the autopilot published (POSITION_TARGET_LOCAL_NED, 10 Hz), each sample once
    log = read_flight_csv(flights[0][1] / "telemetry.csv")
    rows, ref_s = log.sample_rows("ref_time_s")
    north, vn = log["ref_n_m"][rows], log["ref_vn_mps"][rows]
    hover = north[(ref_s >= STEP_S - 2.0) & (ref_s < STEP_S)]
    after = north[(ref_s >= STEP_S) & (ref_s < LAND_S)]
    # THEN it holds the hover until the step's instant and is at the target from the first sample on
    assert np.ptp(hover) < 1e-6 and np.ptp(after) < 1e-6
    assert after[0] - hover[-1] == pytest.approx(SIZE_M, abs=1e-5)
    assert not vn[(ref_s >= STEP_S - 2.0) & (ref_s < LAND_S)].any()  # at rest: no ramp, no trajectory


def truth_north(out: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, true north m, true roll/pitch rate magnitude °/s) from the tlog's relayed truth."""
    tlog = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    by_time = {}  # each sample once
    while (msg := tlog.recv_match(type="HIL_STATE_QUATERNION")) is not None:
        tilt_dps = np.degrees(np.hypot(msg.rollspeed, msg.pitchspeed))
        by_time[msg.time_usec / 1e6] = (truth_ned_m(msg)[0], tilt_dps)
    t = np.array(sorted(by_time))
    north, tilt = (np.array(c) for c in zip(*(by_time[k] for k in t), strict=True))
    return t, north, tilt


def test_the_step_metrics_agree_with_the_relayed_truth(flights: list[tuple[int, Path]]) -> None:
    out = flights[0][1]
    m = summary_of(out)["metrics"]
    t, north, tilt = truth_north(out)
    hover = north[(t >= STEP_S - 1.0) & (t < STEP_S)].mean()
    inside = (t >= STEP_S) & (t < LAND_S)
    r = (north[inside] - hover) / SIZE_M
    t_in = t[inside]
    # rise 10-90 %, overshoot and peak rate as read here from every truth sample (25 Hz; telemetry.csv's
    # 20 Hz rows hold four in five of them); crossings to the nearest sample
    t10, t90 = t_in[np.argmax(r >= 0.1)], t_in[np.argmax(r >= 0.9)]
    assert m["step_rise_time_s"] == pytest.approx(t90 - t10, abs=0.08)
    assert m["step_overshoot_pct"] == pytest.approx(max(0.0, (r.max() - 1.0) * 100.0), abs=0.3)
    peak_dps = tilt[inside].max()
    assert 0.9 * peak_dps <= m["step_peak_tilt_rate_dps"] <= peak_dps * (1 + 1e-5)  # the CSV's 6 digits
    # AND they are those of a controller that flew the step: it rose in under 2 s, without a large
    # overshoot, and ended within the EKF's error of the target (truth) and within 5 % (estimate)
    assert 0.3 < m["step_rise_time_s"] < 2.0 and m["step_overshoot_pct"] < 30.0
    assert abs(r[t_in >= LAND_S - 1.0].mean() - 1.0) * SIZE_M < 0.3
    assert m["est_step_settling_time_5pct_s"] is not None and m["est_step_settling_time_5pct_s"] < HOLD_S
    assert m["est_step_steady_state_error_pct"] < 5.0 and m["step_hover_rms_pct"] < 5.0
    assert m["step_peak_tilt_rate_dps"] > 10.0 and m["step_peak_yaw_rate_dps"] < 10.0


def test_the_same_seed_flies_the_same_step(flights: list[tuple[int, Path]]) -> None:
    first, second = (summary_of(out) for _, out in flights)
    assert flights[1][0] == 0, second["message"]
    flown = {k: v for k, v in first["metrics"].items() if k not in SINCE_ARMING}
    again = {k: second["metrics"][k] for k in flown}
    assert {k for k, v in again.items() if v is None} == {k for k, v in flown.items() if v is None}
    numbers = {k: v for k, v in flown.items() if v is not None}
    assert {k: again[k] for k in numbers} == pytest.approx(numbers, rel=1e-9, abs=1e-12)
    def flown_step(summary: dict[str, Any]) -> dict[str, Any]:  # the ACKs follow the station's timing
        return {k: v for k, v in summary["step"].items() if "acked" not in k}

    assert flown_step(second) == flown_step(first)  # the same hover, setpoint and instants
