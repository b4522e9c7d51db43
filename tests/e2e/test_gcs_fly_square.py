"""End to end: the real plant, autopilot and ground station over loopback UDP, started by the launcher.

Skipped until the ``sitl``, ``autopilot`` and ``launcher`` packages exist. The only assumption about
the launcher's API lives in :func:`stack` and :func:`run_gcs`.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("sitl", reason="the plant (sitl package) is not built yet")
pytest.importorskip("autopilot.app", reason="the autopilot application is not built yet")
pytest.importorskip("launcher.stack", reason="the launcher (launcher.stack.Stack) is not built yet")

from pymavlink import mavutil  # noqa: E402

from flightkit.transport import mavlink  # noqa: E402
from gcs.client import MissionItem, MissionRefusedError, ParamError, connect  # noqa: E402
from gcs.csvlog import read_flight_csv  # noqa: E402
from gcs.plots import FIGURES  # noqa: E402
from gcs.wpl import read_wpl, write_wpl  # noqa: E402

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(900)]
SIDE_M, ALT_M, SPEED_MPS = 10.0, 5.0, 2.0
FLIGHT_TIMEOUT_S = 300


@asynccontextmanager
async def stack(run_dir: Path, controller: str = "mpc", seed: int = 0) -> AsyncIterator[Any]:
    """Plant and autopilot on free loopback ports (the launcher's ``Stack``), stopped on exit."""
    from launcher.stack import Stack

    async with Stack(run_dir, controller=controller, seed=seed) as running:
        yield running


async def run_gcs(running: Any, args: Sequence[str]) -> int:
    """``gcs ARGS --connect <the stack's GCS link>`` as a process; its exit status."""
    return await running.run_gcs(list(args))


async def fly(running: Any, out: Path, controller: str, seed: int = 0) -> int:
    args = ["fly-square", "--side", str(SIDE_M), "--alt", str(ALT_M)]
    args += ["--speed", str(SPEED_MPS), "--controller", controller, "--out", str(out)]
    return await run_gcs(running, [*args, "--timeout", str(FLIGHT_TIMEOUT_S), "--seed", str(seed)])


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, Path]]:
    """One square flight per controller, each on a fresh stack with seed 0."""
    root = tmp_path_factory.mktemp("e2e")

    async def both() -> dict[str, tuple[int, Path]]:
        results = {}
        for controller in ("mpc", "pid"):
            async with stack(root / f"stack-{controller}", controller=controller) as running:
                out = root / controller
                results[controller] = (await fly(running, out, controller), out)
        return results

    return asyncio.run(both())


@pytest.mark.parametrize("controller", ["mpc", "pid"])
def test_fly_square_completes_lands_and_writes_every_file(
    flights: dict[str, tuple[int, Path]], controller: str
) -> None:
    status, out = flights[controller]
    summary = json.loads((out / "summary.json").read_text())
    assert status == 0, summary["message"]
    assert (summary["result"], summary["controller"], summary["seed"]) == ("success", controller, 0)
    for name in ("telemetry.tlog", "telemetry.csv", *FIGURES):
        assert (out / name).stat().st_size > 0, name
    # the tlog is a standard one, with the relayed truth in it
    tlog = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    types = set()
    while (msg := tlog.recv_msg()) is not None:
        types.add(msg.get_type())
    assert {"HEARTBEAT", "HIL_STATE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET"} <= types
    log = read_flight_csv(out / "telemetry.csv")
    assert {"takeoff", "leg1", "leg2", "leg3", "leg4", "land", "landed"} <= set(log["phase"])
    m = summary["metrics"]
    assert m["takeoff_rise_time_s"] is not None and m["takeoff_rise_time_s"] < 10
    assert m["cross_track_straight_rmse_m"] < 0.5 and m["alt_legs_rmse_m"] < 0.5
    assert m["ekf_pos_rmse_m"] < 1.0 and m["ekf_att_rmse_deg"] < 5.0
    assert summary["realtime_factor"] > 1.0


def test_report_compares_the_two_flights(flights: dict[str, tuple[int, Path]], tmp_path: Path) -> None:
    from gcs.cli import main

    assert main(["report", str(flights["mpc"][1]), str(flights["pid"][1]), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "| metric | MPC | PID |" in text and "needs an MPC and a PID run" not in text


def test_client_library_against_the_autopilot(tmp_path: Path) -> None:
    """Missions, parameters and commands through gcs.client, with the real mission and parameter servers."""

    async def session() -> None:
        async with stack(tmp_path / "stack") as running:
            async with connect(running.gcs_url, timeout_s=30) as vehicle:
                home = await anext(vehicle.telemetry.home())
                items = [
                    MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 5.0),
                    MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, home.lat_deg + 5e-5, home.lon_deg, 5.0),
                    MissionItem.at(mavlink.MAV_CMD_NAV_LAND, home.lat_deg, home.lon_deg, 0.0),
                ]
                await vehicle.mission.upload(items)
                assert await vehicle.mission.download() == items
                with pytest.raises(MissionRefusedError, match="MAV_MISSION_UNSUPPORTED"):
                    await vehicle.mission.upload(
                        [MissionItem(mavlink.MAV_CMD_DO_SET_SERVO, params=(1, 1500, 0, 0))]
                    )
                await vehicle.mission.clear()
                assert await vehicle.mission.download() == []
                names = {p.name for p in await vehicle.params.list_all()}
                assert {"CTRL_TYPE", "NAV_ACC_RAD"} <= names
                assert (await vehicle.params.set("CTRL_TYPE", 0)).value == 0
                with pytest.raises(ParamError, match="refused"):
                    await vehicle.params.set("CTRL_TYPE", 7)

    asyncio.run(session())


def test_everyday_commands_against_the_autopilot(tmp_path: Path) -> None:
    async def session() -> None:
        async with stack(tmp_path / "stack") as running:
            assert await run_gcs(running, ["status", "--wait", "30"]) == 0
            assert await run_gcs(running, ["param", "get", "NAV_ACC_RAD"]) == 0
            assert await run_gcs(running, ["param", "set", "NAV_ACC_RAD", "1e9"]) == 1
            speed = MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1, 3, -1, 0))
            write_wpl(tmp_path / "speed.txt", [speed])
            assert await run_gcs(running, ["mission", "upload", str(tmp_path / "speed.txt")]) == 0
            back = tmp_path / "back.txt"
            assert await run_gcs(running, ["mission", "download", str(back)]) == 0
            assert read_wpl(back) == [speed]
            assert await run_gcs(running, ["mission", "clear"]) == 0

    asyncio.run(session())
