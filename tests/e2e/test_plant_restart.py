"""A plant killed in flight and started again, end to end (the real plant, autopilot and ground station):
the autopilot disarms, says so, starts its estimator and commander over, and the next mission flies.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from flightkit.transport import mavlink
from gcs.client import MissionItem, connect
from launcher.process import Component
from launcher.stack import READY_TIMEOUT_S, Stack
from tests.e2e.live import first, leftover_processes, truth_ned_m
from tests.e2e.test_gcs_fly_square import TRACKING_TARGETS_M, fly_square_args

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(600)]
STEP_S = 60.0
CLIMB_M = 2.0  # true height above the ground at which the plant is killed (climbing to 5 m)


async def restart_plant(stack: Stack) -> Component:
    """SIGKILL the plant and start a new one on the same port with the same flags (its own log)."""
    old = next(c for c in stack.components if c.name == "sitl")
    assert old.process is not None
    old.process.kill()
    await old.wait()
    stack.components.remove(old)
    new = Component("sitl", "sitl", old.argv[3:], stack.run_dir / "sitl-restarted.log", cpus=old.cpus)
    stack.components.append(new)
    await new.start()
    await new.wait_ready(READY_TIMEOUT_S)
    return new


def test_a_plant_killed_and_restarted_in_flight_leaves_the_autopilot_disarmed_and_ready(
    tmp_path: Path,
) -> None:
    out = tmp_path / "after-restart"

    async def session() -> tuple[int, list[str]]:
        async with Stack(tmp_path / "run", controller="mpc", seed=0) as stack:
            async with connect(stack.api_url, timeout_s=30) as vehicle:
                # GIVEN a vehicle climbing to 5 m
                home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
                await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks")
                await vehicle.mission.upload(
                    [MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 5.0)]
                )
                ground_m = truth_ned_m(vehicle.connection.latest["HIL_STATE_QUATERNION"])[2]
                await vehicle.commands.arm()
                await vehicle.commands.start_mission()
                await first(vehicle.telemetry.messages("HIL_STATE_QUATERNION"),
                            lambda m: ground_m - truth_ned_m(m)[2] > CLIMB_M, STEP_S, "the climb")
                texts: list[str] = []

                async def collect() -> None:
                    async for msg in vehicle.telemetry.messages("STATUSTEXT"):
                        texts.append(msg.text)

                collector = asyncio.create_task(collect())
                # WHEN the plant is killed and a new one started on its port
                await restart_plant(stack)
                # THEN the autopilot says it is disarmed and, once aligned on the new plant, ready
                await first(vehicle.telemetry.status(), lambda s: not s.armed, STEP_S, "disarmed")
                await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks again")
                collector.cancel()
            # AND the next mission, the square, flies
            status = await stack.run_gcs(fly_square_args(out, "mpc", "--seed", "0", "--timeout", "600"))
        return status, texts

    status, texts = asyncio.run(session())
    assert "Disarmed (plant restarted)" in texts and "Plant restarted: estimator and commander reset" in texts
    assert status == 0
    metrics = json.loads((out / "summary.json").read_text())["metrics"]
    _, _, truth_rmse_m = TRACKING_TARGETS_M["mpc"]
    assert metrics["cross_track_straight_rmse_m"] < truth_rmse_m
    log = (tmp_path / "run" / "autopilot.log").read_text()
    assert log.count("the plant restarted") == 1 and "1 plant restarts, 0 frames failed" in log
    assert leftover_processes(tmp_path) == []
