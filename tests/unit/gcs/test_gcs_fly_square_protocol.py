"""``gcs fly-square`` up to the point where flying would begin, against a protocol peer on real UDP.

The peer answers the mission, parameter and command protocols and reports home and the pre-arm
state; it does not fly, so these tests cover the mission it is given and every early way a flight
ends (refusals, lost link, timeouts). Flying itself is tested end to end (tests/e2e).
"""

from __future__ import annotations

import asyncio
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil

from flightkit.addresses import LinkAddress
from flightkit.frames import geodetic_to_ned
from flightkit.transport import mavlink
from gcs.flight import Outcome
from gcs.fly_square import SquareOptions, fly_and_log
from gcs.progress import Progress
from tests.unit.gcs.gcs_vehicle_peer import PeerParam, VehiclePeer

pytestmark = pytest.mark.timeout(60)
HOME = (47.397742, 8.545594, 488.0)
Flown = tuple[Outcome, VehiclePeer, str]


def fly(
    out: Path,
    controller: str | None = "pid",
    timeout_s: float = 20.0,
    start_at_s: int = 20,
    limits: dict[str, float] | None = None,
    **peer: Any,
) -> Flown:
    """Run fly-square against a fresh peer (the GCS connects out to the peer's port); ``limits``: the
    options' reference limits (``acc_mps2``, ``jerk_mps3``)."""

    async def scenario() -> Flown:
        vehicle = VehiclePeer(LinkAddress("udpin", "127.0.0.1", 0), home=HOME, **peer)
        vehicle.params["MIS_LAUNCH_GRID"] = PeerParam(0.0, mavlink.MAV_PARAM_TYPE_REAL32, 0.0, 10.0)
        await vehicle.start()
        connect = f"udpout:127.0.0.1:{vehicle.link.local_port}"
        opts = SquareOptions(
            connect, 10.0, 5.0, 2.0, controller, out, timeout_s, seed=7, link_timeout_s=0.5,
            start_at_s=start_at_s, **(limits or {}),
        )
        shown = io.StringIO()
        try:
            outcome = await fly_and_log(opts, Progress(shown, is_tty=False))
        finally:
            await vehicle.stop()
        return outcome, vehicle, shown.getvalue()

    return asyncio.run(scenario())


def test_square_mission_is_uploaded_verified_and_arming_refusal_carries_the_reason(tmp_path: Path) -> None:
    # GIVEN a vehicle that refuses to arm and says why
    reason = "Arming denied: EKF not aligned"
    outcome, peer, shown = fly(tmp_path, deny={400: (mavlink.MAV_RESULT_DENIED, reason)})
    # THEN the flight fails with that reason
    assert (outcome.status, outcome.result) == (1, "failed")
    assert outcome.message == f"MAV_CMD_COMPONENT_ARM_DISARM refused: MAV_RESULT_DENIED: {reason}"
    # AND before that the controller was set and the square mission uploaded and read back
    assert peer.params["CTRL_TYPE"].value == 0
    assert [m.command for m in peer.mission] == [22, 178, 16, 16, 16, 16, 21]
    assert len(peer.of_type("MISSION_REQUEST_LIST")) == 1
    corners = [geodetic_to_ned(m.x / 1e7, m.y / 1e7, HOME[2], *HOME)[:2] for m in peer.mission[2:6]]
    assert np.array(corners) == pytest.approx(np.array([[10, 0], [10, 10], [0, 10], [0, 0]]), abs=0.01)
    assert [m.z for m in peer.mission] == [5, 0, 5, 5, 5, 5, 0]
    assert (peer.mission[1].param1, peer.mission[1].param2) == (1, 2)  # ground speed 2 m/s
    frames = [m.frame for m in peer.mission]
    assert frames == [6, 2, 6, 6, 6, 6, 6]  # GLOBAL_RELATIVE_ALT_INT, MISSION for DO_CHANGE_SPEED
    assert "mission of 7 items uploaded and verified, controller pid" in shown
    # AND the logs so far are kept: the tlog has what the vehicle sent
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["result"], summary["message"]) == ("failed", outcome.message)
    assert (summary["controller"], summary["seed"]) == ("pid", 7)
    log = mavutil.mavlink_connection(str(tmp_path / "telemetry.tlog"))
    types = set()
    while (msg := log.recv_msg()) is not None:
        types.add(msg.get_type())
    assert {"HEARTBEAT", "HOME_POSITION", "SYS_STATUS", "MISSION_REQUEST_INT", "COMMAND_ACK"} <= types


def test_upload_refusal_names_the_mission_result(tmp_path: Path) -> None:
    outcome, _, _ = fly(tmp_path, refuse_item=(3, mavlink.MAV_MISSION_NO_SPACE))
    assert outcome.message == "mission upload refused: MAV_MISSION_NO_SPACE at seq 3"


def test_link_lost_after_the_start_is_reported(tmp_path: Path) -> None:
    outcome, peer, _ = fly(tmp_path, controller=None, silence_after=mavlink.MAV_CMD_MISSION_START)
    assert outcome.message == "link lost: no heartbeat from system 1 for 0.5 s"
    assert all(m.param_id != "CTRL_TYPE" for m in peer.of_type("PARAM_SET"))  # no --controller: only read


def test_a_fixed_start_sets_the_launch_grid_and_starts_early_in_the_cell(tmp_path: Path) -> None:
    # GIVEN a vehicle that has just booted (its clock at 0 s) and --start-at 2
    outcome, peer, _ = fly(tmp_path, timeout_s=3.0, start_at_s=2, boot_s=0.0)
    assert outcome.message == "timeout: 3 s passed while flying the mission"
    # THEN the launch grid is 1 s, the vehicle is armed at 0.5 s and the mission started at 1.1 s, so
    # that the vehicle climbs at its next whole second, 2 s, even if the start arrives up to 0.9 s late
    assert peer.params["MIS_LAUNCH_GRID"].value == 1.0
    at_s = {
        msg.command: t_s
        for msg, t_s in zip(peer.received, peer.received_at_s, strict=True)
        if msg.get_type() == "COMMAND_LONG"
    }
    assert 0.5 <= at_s[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] < 0.7
    assert 1.1 <= at_s[mavlink.MAV_CMD_MISSION_START] < 1.3
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["start_at_s"], summary["launch_grid_s"]) == (2, 1.0)
    assert 1.1 <= summary["start_acked_vehicle_time_s"] < 2.0


def test_start_at_zero_starts_at_once_without_a_grid(tmp_path: Path) -> None:
    outcome, peer, shown = fly(tmp_path, timeout_s=1.5, start_at_s=0)
    assert outcome.message == "timeout: 1.5 s passed while flying the mission"
    assert peer.params["MIS_LAUNCH_GRID"].value == 0.0 and "may not repeat" not in shown


def test_timeout_names_what_was_awaited(tmp_path: Path) -> None:
    outcome, _, _ = fly(tmp_path, timeout_s=1.5, prearm_ok=False)
    assert (outcome.status, outcome.message) == (
        1,
        "timeout: 1.5 s passed while waiting for the pre-arm checks",
    )
    outcome, _, _ = fly(tmp_path, timeout_s=2.0)
    assert outcome.message == "timeout: 2 s passed while flying the mission"


def test_the_reference_limits_are_set_before_the_upload_and_recorded(tmp_path: Path) -> None:
    # GIVEN a vehicle with PX4's reference limits, and --acc 6 --jerk 30
    real = mavlink.MAV_PARAM_TYPE_REAL32
    params = VehiclePeer(LinkAddress("udpin", "127.0.0.1", 0)).params
    params["MPC_ACC_HOR"] = PeerParam(2.0, real, 0.5, 8.0)
    params["MPC_JERK_AUTO"] = PeerParam(4.0, real, 0.5, 80.0)
    limits = {"acc_mps2": 6.0, "jerk_mps3": 30.0}
    outcome, peer, shown = fly(tmp_path, timeout_s=2.0, limits=limits, params=params)
    assert outcome.message == "timeout: 2 s passed while flying the mission"
    # THEN both are set before the mission goes up, and the summary says what the reference flew with
    assert (peer.params["MPC_ACC_HOR"].value, peer.params["MPC_JERK_AUTO"].value) == (6.0, 30.0)
    order = [m.get_type() for m in peer.received if m.get_type() in ("PARAM_SET", "MISSION_COUNT")]
    assert order.index("MISSION_COUNT") > max(i for i, kind in enumerate(order) if kind == "PARAM_SET")
    assert "MPC_ACC_HOR 6, MPC_JERK_AUTO 30" in shown
    square = json.loads((tmp_path / "summary.json").read_text())["square"]
    assert square == {"side_m": 10.0, "alt_m": 5.0, "speed_mps": 2.0, "acc_mps2": 6.0, "jerk_mps3": 30.0}


def test_without_the_options_the_limits_are_left_alone_and_a_vehicle_without_them_fails_clearly(
    tmp_path: Path,
) -> None:
    outcome, peer, _ = fly(tmp_path, timeout_s=2.0)
    assert all(m.param_id not in ("MPC_ACC_HOR", "MPC_JERK_AUTO") for m in peer.of_type("PARAM_SET"))
    square = json.loads((tmp_path / "summary.json").read_text())["square"]
    assert (square["acc_mps2"], square["jerk_mps3"]) == (None, None)
    # GIVEN a vehicle that has no MPC_ACC_HOR: --acc fails the flight before the upload, naming it
    outcome, peer, _ = fly(tmp_path, limits={"acc_mps2": 6.0})
    assert outcome.status == 1
    assert outcome.message == "parameter MPC_ACC_HOR not found (no answer after 4 tries)"
    assert peer.of_type("MISSION_COUNT") == []
