"""What every ``gcs fly-*`` mission command does the same way: wait for the vehicle, its home and its
pre-arm checks, choose the controller, set the grids that make one seed one flight, arm and launch at
a fixed vehicle time, follow the flight until the vehicle is disarmed on the ground, log it all and
write summary.json, whatever the outcome.

Each command (``gcs.fly_square``, ``gcs.fly_step``) brings its mission, its metrics and its figures.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol

from flightkit.addresses import AddressError
from flightkit.cli import READY_MARKER
from flightkit.controllers import UnknownControllerError, controller_info, controller_of_type
from flightkit.home import Home, home_from_message
from flightkit.transport import mavlink
from gcs.client import CommandDeniedError, FlightFailedError, GcsError, GcsTimeoutError, ParamError, Vehicle
from gcs.client.connection import Listener, Subscription
from gcs.client.telemetry import from_sys_status
from gcs.csvlog import FlightLog, TelemetryCsv
from gcs.monitor import FlightMonitor
from gcs.progress import Progress
from gcs.summary import versions, write_summary
from gcs.tlog import TlogWriter

HOME_REQUEST_AFTER_S = 3.0
LANDED_WAIT_S = 3.0
GRID_S = 1.0
"""MIS_LAUNCH_GRID (and COM_MODE_GRID) set for a fixed start: the vehicle climbs at the next whole
second after MISSION_START (and changes mode at the next whole second after the command)."""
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


class FlightOptions(Protocol):
    """What every fly-* command line has (units in the names; ``timeout_s`` is wall clock)."""

    connect: str
    controller: str | None
    out_dir: Path
    timeout_s: float
    seed: int | None
    link_timeout_s: float
    start_at_s: int
    plots: bool
    signing_key: bytes | None  # MAVLink 2 signing key of the link; None: unsigned


@dataclass(frozen=True)
class Outcome:
    """How a fly-* run ended: exit status, result word, one-line message."""

    status: int
    result: str
    message: str


INTERRUPTED = Outcome(EXIT_INTERRUPTED, "interrupted", "interrupted by the user")


async def wait_home(vehicle: Vehicle) -> Home:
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


async def wait_prearm(vehicle: Vehicle) -> None:
    """Until SYS_STATUS reports the pre-arm checks passed."""
    with vehicle.connection.subscribe("SYS_STATUS") as inbox:
        latest = vehicle.connection.latest.get("SYS_STATUS")
        if latest is not None and from_sys_status(latest).prearm_ok:
            return
        while not from_sys_status(await inbox.get(None)).prearm_ok:
            pass


async def choose_controller(vehicle: Vehicle, controller: str | None) -> str:
    """Set CTRL_TYPE if asked; returns the controller that will fly (read back from the vehicle)."""
    if controller is not None:
        param = await vehicle.params.set("CTRL_TYPE", controller_info(controller).ctrl_type)
    else:
        param = await vehicle.params.get("CTRL_TYPE")
    try:
        return controller_of_type(param.value).name
    except UnknownControllerError:
        return f"CTRL_TYPE={param.value:g}"


async def set_grid(vehicle: Vehicle, name: str, start_at_s: float, progress: Progress) -> float | None:
    """The grid parameter ``name`` (MIS_LAUNCH_GRID, COM_MODE_GRID) for this start: :data:`GRID_S` with a
    fixed start, 0 without; the value set, or None if the vehicle has no such parameter (the flight
    then follows this station's timing)."""
    try:
        param = await vehicle.params.set(name, GRID_S if start_at_s > 0 else 0.0)
    except (ParamError, GcsTimeoutError) as exc:
        progress.note(f"no {name} ({exc}): the same seed may not repeat this flight exactly")
        return None
    return param.value


def next_whole_s(t_s: float) -> float:
    """The first instant of the :data:`GRID_S` grid after ``t_s`` (s), as the vehicle finds it."""
    return (math.floor(t_s / GRID_S) + 1) * GRID_S


def vehicle_time_s(msg: mavlink.MAVLink_message) -> float:
    """The vehicle's clock (s since boot) of a message of CLOCK_TYPES."""
    if msg.get_type() == "HIL_STATE_QUATERNION":
        return msg.time_usec / 1e6
    return msg.time_boot_ms / 1e3


async def wait_vehicle_time(vehicle: Vehicle, at_s: float) -> float:
    """Until the vehicle's clock reaches ``at_s`` (0: the next clock message); returns the vehicle time
    last heard (s)."""
    with vehicle.connection.subscribe(*CLOCK_TYPES) as inbox:
        while (now_s := vehicle_time_s(await inbox.get(None))) < at_s:
            pass
    return now_s


async def log_landed(vehicle: Vehicle) -> None:
    """Keep logging for LANDED_LOG_S of simulated time (relayed truth), at most LANDED_WAIT_S wall."""
    with vehicle.connection.subscribe("HIL_STATE_QUATERNION") as inbox:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(LANDED_WAIT_S):
                start_us = (await inbox.get()).time_usec
                while (await inbox.get()).time_usec - start_us < LANDED_LOG_S * 1e6:
                    pass


async def launch(
    vehicle: Vehicle, monitor: FlightMonitor, progress: Progress, start_at_s: float, record: dict[str, Any]
) -> None:
    """Arm at ``start_at_s`` − 1.5 s of vehicle time and start the mission at ``start_at_s`` − 0.9 s (at
    once with 0), so that MIS_LAUNCH_GRID has it climb at ``start_at_s``; the vehicle time just after
    the start's ACK goes to ``record["start_acked_vehicle_time_s"]``."""
    send_start_s = start_at_s - START_LEAD_S if start_at_s > 0.0 else 0.0
    monitor.stage = f"waiting for vehicle time {send_start_s - ARM_LEAD_S:g} s"
    await wait_vehicle_time(vehicle, send_start_s - ARM_LEAD_S)
    monitor.stage = "arming"
    await vehicle.commands.arm()
    monitor.stage = f"waiting for vehicle time {send_start_s:g} s"
    await wait_vehicle_time(vehicle, send_start_s)
    monitor.stage = "starting the mission"
    await vehicle.commands.start_mission(0, monitor.last_seq)
    acked_s = await wait_vehicle_time(vehicle, 0.0)  # the vehicle's clock just after the ACK
    record["start_acked_vehicle_time_s"] = acked_s
    if start_at_s > 0.0 and acked_s > start_at_s:
        progress.note(
            f"the mission start was acknowledged at vehicle time {acked_s:.2f} s, after --start-at "
            f"{start_at_s:g} s: the climb may begin a second late, and the seed not repeat this flight"
        )


async def watch_until_landed(
    vehicle: Vehicle,
    monitor: FlightMonitor,
    progress: Progress,
    inbox: Subscription,
    unfinished: Callable[[], str | None],
) -> None:
    """Show progress from ``inbox`` (:data:`MONITOR_TYPES`) until the vehicle is disarmed on the ground.

    A disarm while ``unfinished()`` names what is still to do fails the flight with it."""
    connection = vehicle.connection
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
        if (what := unfinished()) is not None:
            why = f"; last warning: {monitor.last_warning}" if monitor.last_warning else ""
            raise FlightFailedError(f"vehicle disarmed before {what}{why}")
        if monitor.landed_state == "ON_GROUND":
            await log_landed(vehicle)
            progress.update(monitor.status_line(connection.latest), force=True)
            return
        if time.monotonic() - monitor.disarmed_at_s > LANDED_WAIT_S:
            state = monitor.landed_state or "no landed state"
            raise FlightFailedError(f"vehicle disarmed but reports {state}")


async def fly_and_log(
    opts: FlightOptions,
    phases: Sequence[str],
    monitor: FlightMonitor,
    progress: Progress,
    fly: Callable[[Vehicle, dict[str, Any], TelemetryCsv], Awaitable[None]],
    write_results: Callable[[dict[str, Any], Outcome, str, float], list[str]],
    success: str,
) -> Outcome:
    """Fly (``fly(vehicle, record, csv_log)``) with logging;
    ``write_results(record, outcome, started_at, wall_s)``
    (summary and figures) runs whatever the outcome. ``phases``: the flight phase of each mission item
    in telemetry.csv; ``success``: the message of a flight that ended well.

    On cancellation (Ctrl-C) the logs are flushed, the summary says ``interrupted`` and the
    cancellation goes on.
    """
    started_s = time.monotonic()
    started_at = datetime.now(UTC).isoformat(timespec="seconds")
    opts.out_dir.mkdir(parents=True, exist_ok=True)
    tlog = TlogWriter(opts.out_dir / "telemetry.tlog")
    csv_log = TelemetryCsv(opts.out_dir / "telemetry.csv", phases)
    record: dict[str, Any] = {"controller": opts.controller, "autopilot_sw": None}
    outcome = INTERRUPTED
    try:
        outcome = await _fly_logged(
            opts, monitor, progress, record, [tlog.write, csv_log.write], lambda v: fly(v, record, csv_log),
            success,
        )
    finally:
        progress.finish()
        tlog.close()
        csv_log.close()
        wall_s = time.monotonic() - started_s
        files = write_results(record, outcome, started_at, wall_s)
        progress.note(f"{len(files)} files in {opts.out_dir}: {', '.join(files)}")
    return outcome


async def _fly_logged(
    opts: FlightOptions,
    monitor: FlightMonitor,
    progress: Progress,
    record: dict[str, Any],
    listeners: list[Listener],
    fly: Callable[[Vehicle], Awaitable[None]],
    success: str,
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
                await fly(vehicle)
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
    return Outcome(EXIT_OK, "success", success)


def summary_of(
    opts: FlightOptions,
    record: dict[str, Any],
    outcome: Outcome,
    started_at: str,
    wall_s: float,
    log: FlightLog,
    mission: tuple[str, dict[str, Any]],
    metrics: dict[str, Any],
) -> dict[str, Any]:
    """summary.json's content: outcome, configuration, the command's ``mission`` (key, settings), timing,
    ``metrics`` and versions."""
    sim_s = float(log.time_s[-1] - log.time_s[0]) if len(log) > 1 else None
    key, settings = mission
    return {
        "result": outcome.result,
        "message": outcome.message,
        "exit_status": outcome.status,
        "controller": record["controller"],
        "seed": opts.seed,
        "start_at_s": opts.start_at_s,
        "launch_grid_s": record.get("launch_grid_s"),
        "start_acked_vehicle_time_s": record.get("start_acked_vehicle_time_s"),
        key: settings,
        "connect": opts.connect,
        "timeout_s": opts.timeout_s,
        "started_at": started_at,
        "wall_duration_s": round(wall_s, 3),
        "sim_duration_s": sim_s,
        "realtime_factor": round(sim_s / wall_s, 2) if sim_s and wall_s > 0 else None,
        "metrics": metrics,
        "versions": versions(record["autopilot_sw"]),
    }



def write_summary_listing(out_dir: Path, summary: dict[str, Any]) -> list[str]:
    """Write ``out_dir``/summary.json; returns the names of the files in ``out_dir``."""
    write_summary(out_dir / "summary.json", summary)
    return sorted(p.name for p in out_dir.iterdir() if p.is_file())
