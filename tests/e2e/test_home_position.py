"""End to end: home is set at arming from the vehicle's own estimate, where the vehicle truly stands.

The real plant and autopilot (launcher) and the project's client on the GCS link: the vehicle stands
on the ground for 30 s of simulated time, arms, and the HOME_POSITION sent at arming is checked
against the relayed truth: horizontally within 3 σ of the position accuracy the EKF reports then
(ESTIMATOR_STATUS), vertically within 0.10 m.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from flightkit.home import GeodeticPoint, Home, home_from_message
from gcs.client import connect
from launcher.stack import Stack
from tests.e2e.live import first

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(300)]
ON_GROUND_S = 30.0
VERTICAL_MAX_M = 0.10
STEP_S = 120.0


def test_home_at_arming_after_30_s_on_the_ground_is_where_the_vehicle_truly_stands(tmp_path: Path) -> None:
    async def scenario() -> tuple[Home, GeodeticPoint, float, Home]:
        async with Stack(tmp_path / "stack", seed=0) as stack, connect(stack.gcs_url, 30) as vehicle:
            first_home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
            await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks passed")
            # GIVEN the vehicle on the ground for 30 s
            await first(
                vehicle.telemetry.messages("ATTITUDE"), lambda m: m.time_boot_ms >= ON_GROUND_S * 1000,
                STEP_S, f"vehicle time {ON_GROUND_S:g} s",
            )
            homes = vehicle.telemetry.messages("HOME_POSITION")
            pending = asyncio.ensure_future(anext(homes))
            await asyncio.sleep(0)
            # WHEN it arms
            await vehicle.commands.arm()
            msg = await asyncio.wait_for(pending, STEP_S)
            await homes.aclose()
            latest = vehicle.connection.latest
            truth = latest["HIL_STATE_QUATERNION"]
            where = GeodeticPoint(truth.lat * 1e-7, truth.lon * 1e-7, truth.alt * 1e-3)
            accuracy_m = latest["ESTIMATOR_STATUS"].pos_horiz_accuracy
            await vehicle.commands.disarm()
            return home_from_message(msg), where, accuracy_m, first_home

    home, truth, horizontal_sigma_m, first_home = asyncio.run(scenario())
    north, east, down = truth.ned_of(home.lat_deg, home.lon_deg, home.alt_amsl_m)
    # THEN home (re)set at arming is where the vehicle truly stands: within 3 σ of the EKF's reported
    # horizontal accuracy, and within 0.10 m vertically
    assert math.hypot(north, east) <= 3.0 * horizontal_sigma_m, (north, east, horizontal_sigma_m)
    assert abs(down) <= VERTICAL_MAX_M, down
    # AND it is not the origin: HOME_POSITION carries where home is in the local frame
    assert home != first_home
    assert (home.north_m, home.east_m) != (0.0, 0.0)
