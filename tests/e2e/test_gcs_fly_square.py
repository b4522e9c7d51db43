"""End to end: the real plant, autopilot and ground station over loopback UDP, started by the launcher.

The square is flown once per registered controller (seed 0) and judged on the ground station's summary.json
against the targets of the flight-stack issue; the failure paths a user meets (no vehicle, a mission
the autopilot refuses, Ctrl-C in flight) end with one clear message and leave nothing running.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from autopilot.control.registry import CONTROL_CONFIGS, build_controllers, build_inner_loop
from autopilot.paramspec import specs_of
from autopilot.services.mission_items import MissionType
from campaign.spec import load_spec
from flightkit.addresses import parse_link
from flightkit.airframe import load_airframe
from flightkit.controllers import CONTROLLERS, controller_names, label_of
from flightkit.frames import ned_to_geodetic
from flightkit.transport import mavlink
from gcs.client import MissionItem, MissionRefusedError, ParamError, connect
from gcs.csvlog import read_flight_csv
from gcs.plots import FIGURES, motor_wrench
from gcs.solve_stats import SHARE_COLUMNS
from gcs.wpl import read_wpl, write_wpl
from launcher.ports import free_udp_ports
from launcher.stack import Stack
from tests.conftest import ROOT, run_command
from tests.e2e.live import UNSEEDED, first, leftover_processes
from tests.protocol.services.harness import GroundStation, square_fence, square_mission

FENCE = MissionType.FENCE

SIDE_M, ALT_M, SPEED_MPS = 10.0, 5.0, 2.0
FLIGHT_TIMEOUT_S = 120
# the first test carries the module fixture, one flight per registered controller
pytestmark = [pytest.mark.e2e, pytest.mark.timeout(60 + (FLIGHT_TIMEOUT_S + 30) * len(controller_names()))]
LOG_FILES = ("telemetry.tlog", "telemetry.csv", "summary.json", *FIGURES)  # shared/CONTRACT.md "Logs"
TLOG_CONTENT = {
    "HEARTBEAT": "vehicle state",
    "HIL_STATE_QUATERNION": "truth",
    "LOCAL_POSITION_NED": "estimate",
    "ATTITUDE_TARGET": "controller output",
    "POSITION_TARGET_LOCAL_NED": "reference",
    "SERVO_OUTPUT_RAW": "motors",
    "MISSION_ITEM_REACHED": "mission events",
}
# issue #4 targets (issue #12 for the LQR and mpc-att): (estimate RMSE, estimate max, truth RMSE) of the
# cross-track error on straight legs, m
TRACKING_TARGETS_M = {
    "mpc": (0.08, 0.25, 0.20),
    "pid": (0.25, None, 0.35),
    "lqr": (0.08, None, 0.20),
    "mpc-att": (0.08, None, 0.20),
}
RISE_TIME_MAX_S, OVERSHOOT_MAX_PCT = 3.0, 5.0


def controllers_with_a_solver() -> list[str]:
    """The registered controllers whose diagnostics carry solver statistics (an online solver, with a
    fallback whose steps MPC_FALLBK counts)."""
    values = {spec.name: spec.default for cls in CONTROL_CONFIGS for spec in specs_of(cls)}
    airframe = load_airframe()
    built = build_controllers(values, airframe, build_inner_loop(values, airframe).cascade)
    return [name for name, controller in built.items() if controller.diagnostics().solver is not None]


def fly_square_args(out: Path, controller: str, *extra: str) -> list[str]:
    """``gcs fly-square`` with the square of the issue, into ``out``."""
    args = ["fly-square", "--side", str(SIDE_M), "--alt", str(ALT_M), "--speed", str(SPEED_MPS)]
    return [*args, "--controller", controller, "--out", str(out), "--timeout", str(FLIGHT_TIMEOUT_S), *extra]


def tlog_contents(path: Path) -> tuple[set[str], set[int]]:
    """Message types in a tlog read with pymavlink, and the mission items reported reached."""
    tlog = mavutil.mavlink_connection(str(path))
    types, reached = set(), set()
    while (msg := tlog.recv_msg()) is not None:
        types.add(msg.get_type())
        if msg.get_type() == "MISSION_ITEM_REACHED":
            reached.add(msg.seq)
    return types, reached


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, Path]]:
    """One square flight per registered controller, each on a fresh stack with seed 0."""
    root = tmp_path_factory.mktemp("e2e")

    async def every() -> dict[str, tuple[int, Path]]:
        results = {}
        for controller in controller_names():
            out = root / controller
            gcs_args = fly_square_args(out, controller, "--seed", "0")  # listening first, as flystack
            async with Stack(root / f"stack-{controller}", controller=controller, seed=0,
                             gcs_args=gcs_args) as stack:
                results[controller] = (await stack.wait_gcs(), out)
        return results

    flown = asyncio.run(every())
    assert leftover_processes(root) == []
    return flown


@pytest.mark.parametrize("controller", controller_names())
def test_fly_square_completes_lands_and_writes_every_file(
    flights: dict[str, tuple[int, Path]], controller: str
) -> None:
    status, out = flights[controller]
    summary = json.loads((out / "summary.json").read_text())
    assert status == 0, summary["message"]
    assert (summary["result"], summary["controller"], summary["seed"]) == ("success", controller, 0)
    assert summary["message"] == "mission complete, landed and disarmed"
    for name in LOG_FILES:
        assert (out / name).stat().st_size > 0, name
    types, reached = tlog_contents(out / "telemetry.tlog")
    missing = {what for kind, what in TLOG_CONTENT.items() if kind not in types}
    assert not missing, f"the tlog lacks {missing}"
    assert reached == set(range(7))  # takeoff, speed, four corners, land
    log = read_flight_csv(out / "telemetry.csv")
    assert {"takeoff", "leg1", "leg2", "leg3", "leg4", "land", "landed"} <= set(log["phase"])
    assert log["armed"][-1] == 0 and log["landed_state"][-1] == "ON_GROUND"  # the log ends disarmed
    assert summary["realtime_factor"] > 0.0  # recorded; how fast is bench_stack's question, not a test's


@pytest.mark.parametrize("controller", controller_names())
def test_fly_square_meets_the_tracking_and_takeoff_targets(
    flights: dict[str, tuple[int, Path]], controller: str
) -> None:
    m = json.loads((flights[controller][1] / "summary.json").read_text())["metrics"]
    est_rmse_max, est_max_max, truth_rmse_max = TRACKING_TARGETS_M[controller]
    assert m["est_cross_track_straight_rmse_m"] <= est_rmse_max
    if est_max_max is not None:
        assert m["est_cross_track_straight_max_m"] <= est_max_max
    assert m["cross_track_straight_rmse_m"] <= truth_rmse_max
    assert m["takeoff_rise_time_s"] is not None and m["takeoff_rise_time_s"] <= RISE_TIME_MAX_S
    assert m["takeoff_overshoot_pct"] < OVERSHOOT_MAX_PCT
    assert m["alt_legs_rmse_m"] < 0.5 and m["ekf_pos_rmse_m"] < 1.0 and m["ekf_att_rmse_deg"] < 5.0


@pytest.mark.parametrize("controller", controllers_with_a_solver())
def test_a_controller_with_a_solver_never_failed_nor_fell_back(
    flights: dict[str, tuple[int, Path]], controller: str
) -> None:
    # the autopilot's NAMED_VALUE_INT MPC_FAIL / MPC_FALLBK (totals over the controllers; only this
    # one flew), as the ground station last heard them: heard, and zero
    m = json.loads((flights[controller][1] / "summary.json").read_text())["metrics"]
    assert (m["mpc_solve_failures"], m["mpc_fallbacks"]) == (0, 0)


@pytest.mark.parametrize("controller", controller_names())
def test_every_solver_step_is_heard_with_its_constraint_activity(
    flights: dict[str, tuple[int, Path]], controller: str
) -> None:
    # the DEBUG_FLOAT_ARRAY MPC_SOLVES the station heard: every step of the solver, none missed, each kind's
    # share of them, none flown by the fallback, the solve times; nothing for a controller without one
    m = json.loads((flights[controller][1] / "summary.json").read_text())["metrics"]
    figures = ("mpc_solves", "mpc_solves_missed", *SHARE_COLUMNS.values(), "mpc_fallback_share",
               "mpc_solve_p50_ms", "mpc_solve_p99_ms")
    if controller not in controllers_with_a_solver():
        assert all(m[k] is None for k in figures)
        return
    assert m["mpc_solves"] > 50 * 30 and m["mpc_solves_missed"] == 0  # 30 s or more at 50 Hz or faster
    assert all(0.0 <= m[column] <= 1.0 for column in SHARE_COLUMNS.values())
    assert m["mpc_fallback_share"] == 0.0 and 0.0 < m["mpc_solve_p50_ms"] <= m["mpc_solve_p99_ms"]


def test_the_same_seed_flies_the_same_flight(flights: dict[str, tuple[int, Path]], tmp_path: Path) -> None:
    # GIVEN the MPC flight of seed 0; WHEN seed 0 is flown again on a fresh stack
    async def again() -> int:
        gcs_args = fly_square_args(tmp_path / "again", "mpc", "--seed", "0")
        async with Stack(tmp_path / "stack", controller="mpc", seed=0, gcs_args=gcs_args) as stack:
            return await stack.wait_gcs()

    assert asyncio.run(again()) == 0
    runs = (flights["mpc"][1], tmp_path / "again")
    first, second = (json.loads((run / "summary.json").read_text()) for run in runs)
    # THEN both were started within the launch grid's cell before 20 s, climbed at 20 s, and flew the
    # same flight: every figure agrees
    for summary in (first, second):
        assert (summary["start_at_s"], summary["launch_grid_s"]) == (20, 1.0)
        assert 19.1 <= summary["start_acked_vehicle_time_s"] < 20.0
    flown = {k: v for k, v in first["metrics"].items() if k not in UNSEEDED}
    assert {k: second["metrics"][k] for k in flown} == pytest.approx(flown, rel=1e-9, abs=1e-12)


def test_report_compares_every_flight(flights: dict[str, tuple[int, Path]], tmp_path: Path) -> None:
    from gcs.cli import main

    names = controller_names()
    assert main(["report", *(str(flights[c][1]) for c in names), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    assert f"| metric | {' | '.join(label_of(c) for c in names)} |" in text
    assert "| share of solver steps with rate active |" in text
    cross_track = next(line for line in text.splitlines() if "lower steady-state cross-track" in line)
    assert "of PID)" in cross_track and "no data" not in cross_track


@pytest.mark.parametrize("controller", controller_names())
def test_fig2_sets_eq_10_of_the_motors_beside_the_controllers_own_command(
    flights: dict[str, tuple[int, Path]], controller: str
) -> None:
    # GIVEN the logged motor commands and the controller's own u1..u4 (CTRL_U) while it flew
    log = read_flight_csv(flights[controller][1] / "telemetry.csv")
    command = log.control_wrench()
    flying = np.isfinite(command).all(axis=1)
    cmds = log.motor_commands()[flying]
    within = ((cmds > 0.05 + 1e-4) & (cmds < 1.0 - 1e-4)).all(axis=1)  # no motor at MOT_CMD_MIN / MAX
    # THEN eq (10) of the motors is the command wherever the allocator had no motor at a limit: most
    # of the flight (the takeoff and the touchdown put motors at idle)
    assert flying.sum() > 400 and within.mean() > 0.9
    from_motors = motor_wrench(log)[flying]
    assert from_motors[within] == pytest.approx(command[flying][within], rel=1e-5, abs=1e-5)  # %.6g


AGGRESSIVE_SPEC = ROOT / "bench" / "campaigns" / "aggressive.toml"


@pytest.mark.timeout(FLIGHT_TIMEOUT_S + 60)
def test_the_aggressive_square_flies_at_its_speed_and_the_tilt_limit_and_lands(tmp_path: Path) -> None:
    # GIVEN the aggressive square's flags (bench/campaigns/aggressive.toml: a 30 m side at 8 m/s, the
    # reference allowed 6 m/s² and 30 m/s³) WHEN the MPC flies it
    flags = [f"--{name.replace('_', '-')}={value}" for name, value in load_spec(AGGRESSIVE_SPEC).mission
             if not isinstance(value, bool)]
    out = tmp_path / "aggressive"
    args = ["fly-square", *flags, "--no-plots", "--controller", "mpc", "--seed", "0", "--out", str(out)]

    async def fly() -> int:
        async with Stack(tmp_path / "stack", controller="mpc", seed=0) as stack:
            return await stack.run_gcs([*args, "--timeout", str(FLIGHT_TIMEOUT_S)])

    status = asyncio.run(fly())
    summary = json.loads((out / "summary.json").read_text())
    # THEN it completes and lands, the reference ran at 8 m/s and accelerated at 6 m/s² (2 by default)
    assert status == 0, summary["message"]
    assert (summary["square"]["acc_mps2"], summary["square"]["jerk_mps3"]) == (6.0, 30.0)
    log = read_flight_csv(out / "telemetry.csv")
    rows, t_s = log.sample_rows("ref_time_s")
    ref_v = np.column_stack([log["ref_vn_mps"][rows], log["ref_ve_mps"][rows]])
    assert np.nanmax(np.hypot(*ref_v.T)) == pytest.approx(8.0, abs=0.05)
    ref_acc = np.hypot(*(np.diff(ref_v, axis=0) / np.diff(t_s)[:, None]).T)
    assert 5.5 < np.nanmax(ref_acc) <= 6.05
    # AND the vehicle leant into it up to the tilt limit MPC_TILTMAX_AIR (35°), not beyond
    tilt_deg = np.degrees(np.maximum(np.abs(log["truth_roll_rad"]), np.abs(log["truth_pitch_rad"])))
    assert 33.0 < np.nanmax(tilt_deg) < 36.0
    assert np.nanmax(np.hypot(log["truth_vn_mps"], log["truth_ve_mps"])) > 7.5


def test_client_library_against_the_autopilot(tmp_path: Path) -> None:
    """Missions, parameters and commands through gcs.client, with the real mission and parameter servers."""

    async def session() -> None:
        async with Stack(tmp_path / "stack") as stack, connect(stack.gcs_url, timeout_s=30) as vehicle:
            home = await anext(vehicle.telemetry.home())
            items = [
                MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 5.0),
                MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, home.lat_deg + 5e-5, home.lon_deg, 5.0),
                MissionItem.at(mavlink.MAV_CMD_NAV_LAND, home.lat_deg, home.lon_deg, 0.0),
            ]
            await vehicle.mission.upload(items)
            assert await vehicle.mission.download() == items
            with pytest.raises(MissionRefusedError, match="MAV_MISSION_UNSUPPORTED"):
                servo = MissionItem(mavlink.MAV_CMD_DO_SET_SERVO, params=(1, 1500, 0, 0))
                await vehicle.mission.upload([servo])
            await vehicle.mission.clear()
            assert await vehicle.mission.download() == []
            names = {p.name for p in await vehicle.params.list_all()}
            assert {"CTRL_TYPE", "NAV_ACC_RAD"} <= names
            assert (await vehicle.params.set("CTRL_TYPE", 0)).value == 0
            top = len(CONTROLLERS) - 1
            refused = rf"kept 0, refused 7 \(CTRL_TYPE: 7 out of range \[0, {top}\]"
            with pytest.raises(ParamError, match=refused):
                await vehicle.params.set("CTRL_TYPE", 7)
            with pytest.raises(ParamError, match="the vehicle: unknown parameter NO_SUCH"):  # at once
                await vehicle.params.get("NO_SUCH")

    asyncio.run(session())


def test_the_current_item_is_the_commanders_and_a_fence_sits_beside_the_mission(tmp_path: Path) -> None:
    """A pymavlink station on the GCS link against the real autopilot: set current both ways, a fence."""

    async def session() -> None:
        async with Stack(tmp_path / "stack") as stack:
            gcs = await GroundStation.open(parse_link(stack.gcs_url).port)
            try:
                await gcs.wait_connected(30.0)
                stream_off = (mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, -1)  # only MISSION_CURRENT on change
                ack = await gcs.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, *stream_off)
                assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
                mission = square_mission()
                assert await gcs.upload(mission) == mavlink.MAV_MISSION_ACCEPTED
                assert await gcs.upload(square_fence(), mission_type=FENCE) == mavlink.MAV_MISSION_ACCEPTED
                # WHEN the station sets item 3 by MISSION_SET_CURRENT THEN MISSION_CURRENT says 3
                gcs.mav.mission_set_current_send(1, 1, 3)
                current = await gcs.expect("MISSION_CURRENT", 2.0, lambda m: m.seq == 3)
                assert current is not None and current.total == len(mission)
                # WHEN it sets item 1 by DO_SET_MISSION_CURRENT THEN the same, and item 42 is refused
                ack = await gcs.command_long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 1)
                assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
                assert await gcs.expect("MISSION_CURRENT", 2.0, lambda m: m.seq == 1) is not None
                ack = await gcs.command_long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 42)
                assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED
                # AND the download marks item 1 current; the fence is there beside the mission
                downloaded = await gcs.download()
                assert isinstance(downloaded, list) and [m.current for m in downloaded].index(1) == 1
                fence = await gcs.download(mission_type=FENCE)
                assert isinstance(fence, list) and len(fence) == len(square_fence())
            finally:
                gcs.close()

    asyncio.run(session())


def test_everyday_commands_against_the_autopilot(tmp_path: Path) -> None:
    async def session() -> None:
        async with Stack(tmp_path / "stack") as stack:
            assert await stack.run_gcs(["status", "--wait", "30"]) == 0
            shown = (tmp_path / "stack" / "gcs.log").read_text()
            # the plant's full 3S pack at rest (12.6 V less the avionics' draw); no estimate, no mission
            assert re.search(r"battery 12\.(59|60) V 100 %\n", shown) and "mission   none\n" in shown
            assert await stack.run_gcs(["param", "get", "NAV_ACC_RAD"]) == 0
            assert await stack.run_gcs(["param", "set", "NAV_ACC_RAD", "1e9"]) == 1
            speed = MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1, 3, -1, 0))
            write_wpl(tmp_path / "speed.txt", [speed])
            assert await stack.run_gcs(["mission", "upload", str(tmp_path / "speed.txt")]) == 0
            back = tmp_path / "back.txt"
            assert await stack.run_gcs(["mission", "download", str(back)]) == 0
            assert read_wpl(back) == [speed]
            assert await stack.run_gcs(["mission", "clear"]) == 0

    asyncio.run(session())


def test_a_parameter_the_vehicle_cannot_save_is_set_with_the_vehicles_warning(tmp_path: Path) -> None:
    # GIVEN an autopilot whose state folder cannot be made (a file is in the way)
    blocked = tmp_path / "blocked"
    blocked.write_text("")
    state_dir = ["--state-dir", str(blocked / "state")]

    async def session() -> None:
        async with Stack(tmp_path / "stack", autopilot_args=state_dir) as stack:
            # WHEN a parameter is set THEN it is set (the save follows 0.3 s later, off the loop)
            assert await stack.run_gcs(["param", "set", "NAV_ACC_RAD", "2.5"]) == 0
            assert "NAV_ACC_RAD = 2.5" in (tmp_path / "stack" / "gcs.log").read_text()
            await asyncio.sleep(1.0)
            # AND once that save failed, the next set shows the user why the values will not last
            assert await stack.run_gcs(["param", "set", "NAV_ACC_RAD", "3"]) == 0
            shown = (tmp_path / "stack" / "gcs.log").read_text()
            assert "NAV_ACC_RAD = 3" in shown and "vehicle error: parameters not saved" in shown

    asyncio.run(session())


def test_the_everyday_commands_fly_an_uploaded_mission(tmp_path: Path) -> None:
    # GIVEN the stack and a ground station on the API link (its heartbeats hold off the link-loss
    # failsafe while the one-shot commands come and go)
    async def session() -> None:
        async with Stack(tmp_path / "stack") as stack, connect(stack.api_url, timeout_s=30) as watcher:
            home = await first(watcher.telemetry.home(), lambda h: True, 60, "home")
            await first(watcher.telemetry.health(), lambda h: h.prearm_ok, 60, "pre-arm checks passed")
            north_5m = np.array([5.0, 0.0, 0.0])
            lat, lon, _ = ned_to_geodetic(north_5m, home.lat_deg, home.lon_deg, home.alt_amsl_m)
            write_wpl(tmp_path / "m.txt", [
                MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 3.0),
                MissionItem.at(mavlink.MAV_CMD_NAV_WAYPOINT, lat, lon, 3.0),
                MissionItem.at(mavlink.MAV_CMD_NAV_LAND, home.lat_deg, home.lon_deg, 0.0),
            ])
            # WHEN gcs uploads it, selects AUTO.LOITER and starts the mission (which arms the vehicle)
            with watcher.connection.subscribe("MISSION_ITEM_REACHED") as reached:
                assert await stack.run_gcs(["mission", "upload", str(tmp_path / "m.txt")]) == 0
                assert await stack.run_gcs(["mode", "auto.loiter"]) == 0
                loiter = await first(watcher.telemetry.status(), lambda s: True, 10, "a heartbeat")
                assert str(loiter.mode) == "AUTO.LOITER" and not loiter.armed
                assert await stack.run_gcs(["mission", "start"]) == 0
                # THEN the vehicle flies every item and disarms on the ground
                seen: set[int] = set()
                async with asyncio.timeout(60):
                    while 2 not in seen:
                        seen.add((await reached.get()).seq)
            assert seen == {0, 1, 2}
            await first(watcher.telemetry.status(), lambda s: not s.armed, 60, "disarmed after landing")

    asyncio.run(session())


# -- failure paths ------------------------------------------------------------------------------------


def test_no_vehicle_fails_with_a_clear_message_within_the_timeout(tmp_path: Path) -> None:
    # GIVEN nothing on the link WHEN fly-square runs with a 3 s limit
    (port,) = free_udp_ports(1)
    started_s = time.monotonic()
    result = run_command(
        "gcs", "fly-square", "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "3", "--out", str(tmp_path)
    )
    # THEN it fails after the limit (plus the start of Python) with one line saying so, and logs it
    assert time.monotonic() - started_s < 15
    message = f"no vehicle heard on udpin:127.0.0.1:{port} within 3 s"
    assert result.returncode == 1
    assert result.stderr.strip().splitlines()[-1] == f"gcs fly-square: error: {message}"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["result"], summary["message"], summary["exit_status"]) == ("failed", message, 1)


def test_refused_mission_fails_naming_the_ack_code(tmp_path: Path) -> None:
    # GIVEN the stack WHEN the square is asked at 60 m/s (DO_CHANGE_SPEED allows 0…50)
    async def fly() -> int:
        async with Stack(tmp_path / "stack") as stack:
            return await stack.run_gcs(["fly-square", "--speed", "60", "--out", str(tmp_path / "out")])

    status = asyncio.run(fly())
    # THEN the autopilot's MISSION_ACK code is what the user reads, and the vehicle never armed
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert status == 1
    assert summary["message"] == "mission upload refused: MAV_MISSION_INVALID_PARAM2 at seq 1"
    assert "gcs fly-square: error: mission upload refused: MAV_MISSION_INVALID_PARAM2 at seq 1" in (
        tmp_path / "stack" / "gcs.log").read_text()
    types, _ = tlog_contents(tmp_path / "out" / "telemetry.tlog")
    assert "HEARTBEAT" in types and not read_flight_csv(tmp_path / "out" / "telemetry.csv")["armed"].any()


def test_ctrl_c_in_flight_keeps_the_logs_and_stops_every_process(tmp_path: Path) -> None:
    # GIVEN `flystack fly` in the air (Ctrl-C in a terminal signals the whole foreground group)
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "launcher", "fly", "--controller", "mpc", "--out", str(run_dir),
         "--", "--timeout", str(FLIGHT_TIMEOUT_S)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + FLIGHT_TIMEOUT_S  # a net for a hung stack, not a speed check
        gcs_log = run_dir / "gcs.log"
        while not (gcs_log.exists() and "reached item 3/7" in gcs_log.read_text(errors="replace")):
            assert time.monotonic() < deadline and proc.poll() is None, "the flight did not get to its legs"
            time.sleep(0.1)
        # WHEN the user presses Ctrl-C
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=FLIGHT_TIMEOUT_S)
        # THEN it exits as interrupted, nothing of the run is left, and the logs so far are kept
        assert proc.returncode == 130, err
        assert leftover_processes(run_dir) == []
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        for pid in leftover_processes(run_dir):
            os.kill(pid, signal.SIGKILL)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (summary["result"], summary["exit_status"]) == ("interrupted", 130)
    for name in ("sitl.log", "autopilot.log", "gcs.log", "telemetry.tlog", "telemetry.csv"):
        assert (run_dir / name).stat().st_size > 0, name
    types, reached = tlog_contents(run_dir / "telemetry.tlog")
    assert {"HIL_STATE_QUATERNION", "LOCAL_POSITION_NED"} <= types and {0, 1, 2} <= reached
    log = read_flight_csv(run_dir / "telemetry.csv")
    assert log["armed"].any() and -np.nanmin(log["truth_d_m"]) > ALT_M - 0.5  # it was in the air
