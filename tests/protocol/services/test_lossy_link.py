"""Transfers complete over a link that loses 30 % of the datagrams in each direction (seeded proxy).

Each request round trip then succeeds with probability 0.7 * 0.7 = 0.49, so both sides here allow 15
retries per request (the spec recommends 5, after which 0.51**6 = 1.8 % of requests would still fail;
after 15 it is 2e-5).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from autopilot.services.mission_items import MissionType
from flightkit.transport import mavlink
from tests.protocol.services.harness import (
    GroundStation,
    LossyProxy,
    Vehicle,
    run,
    square_mission,
    vehicle_specs,
)

DROP_RATE = 0.3
RETRIES = 15


@asynccontextmanager
async def lossy(seed: int) -> AsyncIterator[tuple[Vehicle, GroundStation, LossyProxy]]:
    gcs = await GroundStation.open()
    proxy = await LossyProxy.open(gcs.port, DROP_RATE, seed)
    vehicle = await Vehicle.start([proxy.vehicle_port], retry_timeout_s=0.05, max_retries=RETRIES)
    try:
        await gcs.wait_connected()
        yield vehicle, gcs, proxy
    finally:
        await vehicle.stop()
        proxy.close()
        gcs.close()


def _assert_lossy(proxy: LossyProxy) -> None:
    for direction in ("up", "down"):
        total = proxy.dropped[direction] + proxy.forwarded[direction]
        assert 0.15 < proxy.dropped[direction] / total < 0.5, (direction, proxy.dropped, proxy.forwarded)


def test_mission_upload_and_download_complete() -> None:
    async def scenario() -> None:
        async with lossy(seed=5) as (vehicle, gcs, proxy):
            items = square_mission(n=8)  # 11 items

            result = await gcs.upload(items, retries=RETRIES)
            downloaded = await gcs.download(retries=RETRIES)

            assert result == mavlink.MAV_MISSION_ACCEPTED
            stored = vehicle.missions.items(MissionType.MISSION)
            assert [it.command for it in stored] == [i["command"] for i in items]
            assert isinstance(downloaded, list)
            assert [(m.seq, m.command, m.x, m.y) for m in downloaded] == [
                (i["seq"], i["command"], i["x"], i["y"]) for i in items
            ]
            _assert_lossy(proxy)

    run(scenario, timeout_s=20.0)


def test_parameter_set_and_list_complete() -> None:
    async def scenario() -> None:
        async with lossy(seed=11) as (vehicle, gcs, proxy):
            for k in range(10):
                echo = await gcs.param_set(f"TST_GAIN_{k:02d}", 2.0 + 0.5 * k, retries=RETRIES)
                assert echo is not None and echo.param_value == 2.0 + 0.5 * k
            assert [vehicle.params.get(f"TST_GAIN_{k:02d}") for k in range(10)] == [
                2.0 + 0.5 * k for k in range(10)
            ]

            params = await gcs.param_list(idle_timeout_s=0.1, rounds=RETRIES)

            assert sorted(params) == sorted(s.name for s in vehicle_specs())
            assert params["TST_GAIN_03"].param_value == 3.5
            _assert_lossy(proxy)

    run(scenario, timeout_s=20.0)
