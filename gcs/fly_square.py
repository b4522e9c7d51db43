"""``gcs fly-square``: fly the square mission once, log it, and say whether it worked.

Wait for the vehicle and its pre-arm checks, optionally choose the controller (CTRL_TYPE), upload
takeoff → DO_CHANGE_SPEED → the square's corners (north, then east, back to home) → land, verify by
download, arm, start, follow the flight live, and succeed only once the mission completed and the
vehicle landed and disarmed. Logs go to the output folder as they come; summary and plots (unless
``--no-plots``) at the end.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from flightkit.addresses import AddressError
from flightkit.cli import READY_MARKER
from flightkit.controllers import UnknownControllerError, controller_info, controller_of_type, label_of
from flightkit.home import Home, home_from_message
from flightkit.transport import mavlink
from gcs.client import CommandDeniedError, FlightFailedError, GcsError, GcsTimeoutError, ParamError, Vehicle
from gcs.client.connection import Listener
from gcs.client.errors import MissionMismatchError
from gcs.client.telemetry import from_sys_status
from gcs.csvlog import TelemetryCsv, read_flight_csv
from gcs.metrics import flight_metrics
from gcs.monitor import FlightMonitor
from gcs.plots import Run, write_figures
from gcs.progress import Progress
from gcs.square import PHASES, mission_difference, square_mission
from gcs.summary import versions, write_summary
from gcs.tlog import TlogWriter

HOME_REQUEST_AFTER_S = 3.0
LANDED_WAIT_S = 3.0
LAUNCH_GRID_S = 1.0
"""MIS_LAUNCH_GRID set for a fixed start: the vehicle climbs at the next whole second after MISSION_START."""
START_LEAD_S = 0.9  # MISSION_START this long before --start-at: early in the launch grid's cell, so
# that it may arrive up to 0.9 s of vehicle time late (90 ms of wall time at 10x) and launch at S
ARM_LEAD_S = 0.6  # arming this long before MISSION_START (S - 1.5 s), so the motors idle steadily by then
LANDED_LOG_S = 0.5  # simulated time still logged after the disarm, so the logs end disarmed on the ground
MONITOR_TYPES = ("HEARTBEAT", "MISSION_CURRENT", "MISSION_ITEM_REACHED", "EXTENDED_SYS_STATE", "STATUSTEXT")
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
DEFAULT_START_AT_S = 20
"""Vehicle time (whole s since its boot, simulated) at which the mission climbs: one seed, one flight."""
CLOCK_TYPES = ("ATTITUDE", "LOCAL_POSITION_NED", "HIL_STATE_QUATERNION")
"""Streams whose stamps give the vehicle's clock (ms since boot, or µs for the relayed truth)."""


@dataclass(frozen=True)
class SquareOptions:
    """The command line of ``gcs fly-square`` (units in the names; ``timeout_s`` is wall clock)."""

    connect: str
    side_m: float
    alt_m: float
    speed_mps: float
    controller: str | None
    out_dir: Path
    timeout_s: float
    seed: int | None = None
    link_timeout_s: float = 5.0
    start_at_s: int = DEFAULT_START_AT_S
    plots: bool = True
    signing_key: bytes | None = None


async def _wait_home(vehicle: Vehicle) -> Home:
    """The vehicle's home; asked for every few seconds until it comes."""
    with vehicle.connection.subscribe("HOME_POSITION") as inbox:
        latest = vehicle.connection.latest.get("HOME_POSITION")
        if latest is not None:
            return home_from_message(latest)
        while True:
            try:
                return home_from_message(await inbox.get(HOME_REQUEST_AFTER_S))
            except GcsTimeoutError:
                pass
            try:
                await vehicle.commands.request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            except CommandDeniedError as exc:  # no home yet: keep waiting
                if exc.result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                    raise


async def _wait_prearm(vehicle: Vehicle) -> None:
    """Until SYS_STATUS reports the pre-arm checks passed."""
    with vehicle.connection.subscribe("SYS_STATUS") as inbox:
        latest = vehicle.connection.latest.get("SYS_STATUS")
        if latest is not None and from_sys_status(latest).prearm_ok:
            return
        while not from_sys_status(await inbox.get(None)).prearm_ok:
            pass


async def _choose_controller(vehicle: Vehicle, controller: str | None) -> str:
    """Set CTRL_TYPE if asked; returns the controller that will fly (read back from the vehicle)."""
    if controller is not None:
        param = await vehicle.params.set("CTRL_TYPE", controller_info(controller).ctrl_type)
    else:
        param = await vehicle.params.get("CTRL_TYPE")
    try:
        return controller_of_type(param.value).name
    except UnknownControllerError:
        return f"CTRL_TYPE={param.value:g}"


async def _set_launch_grid(vehicle: Vehicle, start_at_s: float, progress: Progress) -> float | None:
    """MIS_LAUNCH_GRID for this start (whole seconds with a fixed start, 0 without); the value set, or
    None if the vehicle has no such parameter (its climb then follows this station's timing)."""
    try:
        param = await vehicle.params.set("MIS_LAUNCH_GRID", LAUNCH_GRID_S if start_at_s > 0 else 0.0)
    except (ParamError, GcsTimeoutError) as exc:
        progress.note(f"no launch grid ({exc}): the same seed may not repeat this flight exactly")
        return None
    return param.value


def _vehicle_time_s(msg: mavlink.MAVLink_message) -> float:
    """The vehicle's clock (s since boot) of a message of CLOCK_TYPES."""
    if msg.get_type() == "HIL_STATE_QUATERNION":
        return msg.time_usec / 1e6
    return msg.time_boot_ms / 1e3


async def _wait_vehicle_time(vehicle: Vehicle, start_at_s: float) -> float:
    """Until the vehicle's clock reaches ``start_at_s`` (0: the next clock message); returns the
    vehicle time last heard (s)."""
    with vehicle.connection.subscribe(*CLOCK_TYPES) as inbox:
        while (now_s := _vehicle_time_s(await inbox.get(None))) < start_at_s:
            pass
    return now_s


async def _log_landed(vehicle: Vehicle) -> None:
    """Keep logging for LANDED_LOG_S of simulated time (relayed truth), at most LANDED_WAIT_S wall."""
    with vehicle.connection.subscribe("HIL_STATE_QUATERNION") as inbox:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(LANDED_WAIT_S):
                start_us = (await inbox.get()).time_usec
                while (await inbox.get()).time_usec - start_us < LANDED_LOG_S * 1e6:
                    pass


async def _follow(
    vehicle: Vehicle, monitor: FlightMonitor, progress: Progress, start_at_s: float, record: dict[str, Any]
) -> None:
    """Arm, start the mission at ``start_at_s`` of vehicle time, and show progress until the vehicle is
    disarmed on the ground with the mission done."""
    connection = vehicle.connection
    with connection.subscribe(*MONITOR_TYPES) as inbox:
        send_start_s = start_at_s - START_LEAD_S if start_at_s > 0.0 else 0.0
        monitor.stage = f"waiting for vehicle time {send_start_s - ARM_LEAD_S:g} s"
        await _wait_vehicle_time(vehicle, send_start_s - ARM_LEAD_S)
        monitor.stage = "arming"
        await vehicle.commands.arm()
        monitor.stage = f"waiting for vehicle time {send_start_s:g} s"
        await _wait_vehicle_time(vehicle, send_start_s)
        monitor.stage = "starting the mission"
        await vehicle.commands.start_mission(0, monitor.last_seq)
        acked_s = await _wait_vehicle_time(vehicle, 0.0)  # the vehicle's clock just after the ACK
        record["start_acked_vehicle_time_s"] = acked_s
        if start_at_s > 0.0 and acked_s > start_at_s:
            progress.note(
                f"the mission start was acknowledged at vehicle time {acked_s:.2f} s, after --start-at "
                f"{start_at_s:g} s: the climb may begin a second late, and the seed not repeat this flight"
            )
        monitor.stage = "flying the mission"
        while True:
            try:
                line = monitor.on_message(await inbox.get(0.1))
            except GcsTimeoutError:
                line = None
            if line is not None:
                progress.note(line)
            if progress.due():
                progress.update(monitor.status_line(connection.latest))
            if monitor.disarmed_at_s is None:
                continue
            if not monitor.mission_done:
                why = f"; last warning: {monitor.last_warning}" if monitor.last_warning else ""
                raise FlightFailedError(
                    f"vehicle disarmed before the mission completed (item {monitor.current_seq + 1}/"
                    f"{len(monitor.items)}){why}"
                )
            if monitor.landed_state == "ON_GROUND":
                await _log_landed(vehicle)
                progress.update(monitor.status_line(connection.latest), force=True)
                return
            if time.monotonic() - monitor.disarmed_at_s > LANDED_WAIT_S:
                raise FlightFailedError(
                    f"vehicle disarmed but reports {monitor.landed_state or 'no landed state'}"
                )


async def fly(
    vehicle: Vehicle, opts: SquareOptions, monitor: FlightMonitor, progress: Progress, record: dict[str, Any]
) -> None:
    """The flight itself; any failure raises a :class:`GcsError` with the one-line reason."""
    await vehicle.connection.wait_vehicle(None)
    progress.note(f"vehicle {vehicle.connection.vehicle_sysid} heard on {opts.connect}")
    monitor.stage = "waiting for the home position"
    home = await _wait_home(vehicle)
    monitor.items = square_mission(home, opts.side_m, opts.alt_m, opts.speed_mps)
    monitor.stage = "waiting for the pre-arm checks"
    progress.note("waiting for the pre-arm checks")
    await _wait_prearm(vehicle)
    monitor.stage = "choosing the controller"
    record["controller"] = await _choose_controller(vehicle, opts.controller)
    record["launch_grid_s"] = await _set_launch_grid(vehicle, opts.start_at_s, progress)
    monitor.stage = "uploading the mission"
    await vehicle.mission.upload(monitor.items)
    monitor.stage = "verifying the mission"
    difference = mission_difference(monitor.items, await vehicle.mission.download())
    if difference is not None:
        raise MissionMismatchError(f"mission verification failed: {difference}")
    progress.note(
        f"mission of {len(monitor.items)} items uploaded and verified, controller {record['controller']}, "
        f"home {home.lat_deg:.6f}, {home.lon_deg:.6f}"
    )
    await _follow(vehicle, monitor, progress, opts.start_at_s, record)
    progress.note("mission complete: landed and disarmed")


@dataclass(frozen=True)
class Outcome:
    """How a fly-square run ended: exit status, result word, one-line message."""

    status: int
    result: str
    message: str


async def fly_and_log(opts: SquareOptions, progress: Progress) -> Outcome:
    """Fly with logging; summary (and plots, unless interrupted or ``--no-plots``) are written whatever the
    outcome.

    On cancellation (Ctrl-C) the logs are flushed, the summary says ``interrupted`` and the
    cancellation goes on.
    """
    started_s = time.monotonic()
    started_at = datetime.now(UTC).isoformat(timespec="seconds")
    opts.out_dir.mkdir(parents=True, exist_ok=True)
    tlog = TlogWriter(opts.out_dir / "telemetry.tlog")
    csv_log = TelemetryCsv(opts.out_dir / "telemetry.csv", PHASES)
    monitor = FlightMonitor([], opts.side_m)
    record: dict[str, Any] = {"controller": opts.controller, "autopilot_sw": None}
    outcome = INTERRUPTED
    try:
        outcome = await _fly_logged(opts, monitor, progress, record, [tlog.write, csv_log.write])
    finally:
        progress.finish()
        tlog.close()
        csv_log.close()
        wall_s = time.monotonic() - started_s
        files = write_results(opts, record, outcome, started_at, wall_s)
        progress.note(f"{len(files)} files in {opts.out_dir}: {', '.join(files)}")
    return outcome


INTERRUPTED = Outcome(EXIT_INTERRUPTED, "interrupted", "interrupted by the user")


async def _fly_logged(
    opts: SquareOptions,
    monitor: FlightMonitor,
    progress: Progress,
    record: dict[str, Any],
    listeners: list[Listener],
) -> Outcome:
    """Open the link and fly within the wall-clock timeout; failures become an :class:`Outcome`."""
    try:
        vehicle = await Vehicle.open(opts.connect, listeners, opts.link_timeout_s, opts.signing_key)
    except AddressError as exc:
        return Outcome(EXIT_USAGE, "failed", str(exc))
    progress.note(f"{READY_MARKER} listening on {opts.connect} for the vehicle")  # for the launcher
    try:
        try:
            async with asyncio.timeout(opts.timeout_s) as deadline:
                await fly(vehicle, opts, monitor, progress, record)
        finally:
            autopilot = vehicle.connection.latest.get("AUTOPILOT_VERSION")
            record["autopilot_sw"] = autopilot.flight_sw_version if autopilot is not None else None
            await vehicle.close()
    except TimeoutError as exc:
        if not deadline.expired():
            return Outcome(EXIT_FAILED, "failed", str(exc))
        limit = f"{opts.timeout_s:g} s"
        if monitor.stage == "waiting for the vehicle":
            return Outcome(EXIT_FAILED, "failed", f"no vehicle heard on {opts.connect} within {limit}")
        return Outcome(EXIT_FAILED, "failed", f"timeout: {limit} passed while {monitor.stage}")
    except GcsError as exc:
        return Outcome(EXIT_FAILED, "failed", str(exc))
    return Outcome(EXIT_OK, "success", "mission complete, landed and disarmed")


def write_results(
    opts: SquareOptions, record: dict[str, Any], outcome: Outcome, started_at: str, wall_s: float
) -> list[str]:
    """summary.json (always) and the figures (unless interrupted); returns the file names in the folder."""
    log = read_flight_csv(opts.out_dir / "telemetry.csv")
    metrics = flight_metrics(log, opts.side_m, opts.alt_m)
    sim_s = float(log.time_s[-1] - log.time_s[0]) if len(log) > 1 else None
    if opts.plots and outcome.status != EXIT_INTERRUPTED and len(log) > 1:
        controller = record["controller"]
        write_figures([Run(label_of(controller), log, opts.side_m, opts.alt_m, controller)], opts.out_dir)
    summary = {
        "result": outcome.result,
        "message": outcome.message,
        "exit_status": outcome.status,
        "controller": record["controller"],
        "seed": opts.seed,
        "start_at_s": opts.start_at_s,
        "launch_grid_s": record.get("launch_grid_s"),
        "start_acked_vehicle_time_s": record.get("start_acked_vehicle_time_s"),
        "square": {"side_m": opts.side_m, "alt_m": opts.alt_m, "speed_mps": opts.speed_mps},
        "connect": opts.connect,
        "timeout_s": opts.timeout_s,
        "started_at": started_at,
        "wall_duration_s": round(wall_s, 3),
        "sim_duration_s": sim_s,
        "realtime_factor": round(sim_s / wall_s, 2) if sim_s and wall_s > 0 else None,
        "metrics": metrics,
        "versions": versions(record["autopilot_sw"]),
    }
    write_summary(opts.out_dir / "summary.json", summary)
    return sorted(p.name for p in opts.out_dir.iterdir() if p.is_file())
