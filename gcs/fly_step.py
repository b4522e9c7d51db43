"""``gcs fly-step``: take off, hover, one step of the setpoint along one axis, hold, land; the step
response on truth and on the estimate.

The flight, on the vehicle's clock (S = ``--start-at``, whole seconds):

- S: the takeoff climb to ``--alt`` over home (a one-item mission, started as ``gcs fly-square``
  starts its own: MIS_LAUNCH_GRID 1 s, arm at S − 1.5 s, MISSION_START at S − 0.9 s); after it the
  vehicle holds in AUTO.LOITER;
- S + ``--hover``: the step. From 0.9 s before, the station streams the step setpoint
  (:mod:`gcs.step`: the hover reference moved by ``--size`` along ``--axis``, with zero velocity) and
  asks for OFFBOARD; with COM_MODE_GRID 1 s the vehicle switches at the instant and its reference
  jumps to the target there, between two 50 Hz steps of the position controller: every row of the
  reference horizon the controllers read (the MPC's whole preview included) is the target from that
  step on, with zero velocity and acceleration, and none before it (the setpoint did not exist);
- S + ``--hover`` + ``--hold``: the landing (NAV_LAND asked 0.9 s before, made at the instant);
- landed and disarmed: the flight succeeded.

So the ground station's timing never enters the flight: one seed is one flight. With ``--start-at 0``
no grid is set (nor on a vehicle without COM_MODE_GRID), each command acts when it arrives, and the
step instant is taken as the vehicle time just after the OFFBOARD switch was acknowledged. Logs as
``gcs fly-square``'s (telemetry.csv's ``phase`` is ``flight`` while armed); summary.json has the
step's settings and instants under ``step`` and its metrics (:mod:`gcs.step_metrics`) with the
estimator's; figures unless ``--no-plots``.
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flightkit.controllers import label_of
from gcs.client import FlightFailedError, GcsTimeoutError, MissionMismatchError, Vehicle
from gcs.client.modes import AUTO_LAND, AUTO_LOITER, OFFBOARD, FlightMode
from gcs.csvlog import TelemetryCsv, read_flight_csv
from gcs.flight import (
    DEFAULT_START_AT_S,
    EXIT_INTERRUPTED,
    MONITOR_TYPES,
    START_LEAD_S,
    Outcome,
    choose_controller,
    launch,
    next_whole_s,
    set_grid,
    summary_of,
    wait_home,
    wait_prearm,
    wait_vehicle_time,
    watch_until_landed,
    write_summary_listing,
)
from gcs.flight import fly_and_log as fly_and_log_with
from gcs.metrics import armed_time_s, estimator_error_metrics, solver_counts, truth_and_estimate
from gcs.monitor import FlightMonitor
from gcs.plots import STEP_FIGURE, TIME_SERIES_FIGURES, Run, write_figures, write_step_figure
from gcs.progress import Progress
from gcs.square import mission_difference
from gcs.step import step_target, takeoff_mission
from gcs.step_metrics import UNITS, StepWindow, step_metrics

SUCCESS = "step flown, landed and disarmed"
MODE_WAIT_S = 5.0
"""Wall time to wait for the HEARTBEAT that shows a mode change made (the vehicle sends it at 1 Hz of
its own clock, ten times faster than wall time unthrottled)."""


@dataclass(frozen=True)
class StepOptions:
    """The command line of ``gcs fly-step`` (units in the names; ``size`` m or degrees (yaw), the step
    instants whole seconds of vehicle time; ``timeout_s`` is wall clock)."""

    connect: str
    axis: str
    size: float
    alt_m: float
    hover_s: int
    hold_s: int
    controller: str | None
    out_dir: Path
    timeout_s: float
    seed: int | None = None
    link_timeout_s: float = 5.0
    start_at_s: int = DEFAULT_START_AT_S
    plots: bool = True
    signing_key: bytes | None = None


async def _wait_mode(vehicle: Vehicle, mode: FlightMode, what: str) -> None:
    """Until a HEARTBEAT shows ``mode``; FlightFailedError after :data:`MODE_WAIT_S` (wall)."""
    custom_mode = mode.custom_mode
    with vehicle.connection.subscribe("HEARTBEAT") as inbox:
        try:
            async with asyncio.timeout(MODE_WAIT_S):
                while (await inbox.get()).custom_mode != custom_mode:
                    pass
        except TimeoutError:
            raise FlightFailedError(f"the vehicle did not switch to {mode} for {what}") from None


async def _timed_command(
    vehicle: Vehicle, monitor: FlightMonitor, progress: Progress, gridded: bool, at_s: float, what: str,
    command: Any,
) -> float:
    """Send ``command()`` so that the mode grid makes it at vehicle time ``at_s`` (0.9 s before it; at
    ``at_s`` without a grid); the vehicle time just after its ACK."""
    send_s = at_s - START_LEAD_S if gridded else at_s
    monitor.stage = f"waiting for vehicle time {send_s:g} s ({what})"
    await wait_vehicle_time(vehicle, send_s)
    monitor.stage = what
    await command()
    acked_s = await wait_vehicle_time(vehicle, 0.0)
    if gridded and acked_s > at_s:
        progress.note(
            f"{what} acknowledged at vehicle time {acked_s:.2f} s, after its instant {at_s:g} s: it comes a "
            "second late, and the seed may not repeat this flight"
        )
    return acked_s


async def _step_and_land(
    vehicle: Vehicle, monitor: FlightMonitor, progress: Progress, opts: StepOptions, step: dict[str, Any]
) -> None:
    """From the hover: the step at ``step["step_at_s"]``, the landing at ``step["land_at_s"]`` (on the
    vehicle's COM_MODE_GRID if it has one: ``step["mode_grid_s"]``)."""
    gridded = bool(step["mode_grid_s"])
    check_s = step["step_at_s"] - (START_LEAD_S if gridded else 0.0)
    monitor.stage = f"climbing and hovering until vehicle time {check_s:g} s"
    await wait_vehicle_time(vehicle, check_s)
    if monitor.mode != str(AUTO_LOITER) or monitor.landed_state != "IN_AIR":
        state = f"{monitor.mode}, {monitor.landed_state or 'no landed state'}"
        raise FlightFailedError(
            f"not hovering at vehicle time {check_s:g} s ({state}): the takeoff takes longer than --hover"
        )
    hover = vehicle.connection.latest["POSITION_TARGET_LOCAL_NED"]
    target = step_target(hover, opts.axis, opts.size)
    step["hover_reference_ned_m"] = [hover.x, hover.y, hover.z]
    step["hover_reference_yaw_rad"] = hover.yaw
    step["setpoint_ned_m"], step["setpoint_yaw_rad"] = list(target.pos_ned_m), target.yaw_rad
    async with vehicle.offboard.streaming(target):
        acked_s = await _timed_command(
            vehicle, monitor, progress, gridded, step["step_at_s"], "the step (OFFBOARD)",
            lambda: vehicle.commands.set_mode(OFFBOARD),
        )
        step["step_acked_vehicle_time_s"] = acked_s
        step["step_time_s"] = _effective_s(step["step_at_s"], acked_s, gridded)
        what = f"{opts.size:g} {UNITS[opts.axis]} {opts.axis}"
        progress.note(f"step of {what} at vehicle time {step['step_time_s']:g} s")
        acked_s = await _timed_command(
            vehicle, monitor, progress, gridded, step["land_at_s"], "the landing", vehicle.commands.land
        )
        step["land_acked_vehicle_time_s"] = acked_s
        step["land_time_s"] = _effective_s(step["land_at_s"], acked_s, gridded)
        await _wait_mode(vehicle, AUTO_LAND, "the landing")  # until then OFFBOARD follows the stream
    monitor.stage = "landing"


def _effective_s(at_s: float, acked_s: float, gridded: bool) -> float:
    """When a command sent for ``at_s`` acted: its grid instant, or the next one after a late ACK; the
    ACK's vehicle time without a grid."""
    if not gridded:
        return acked_s
    return at_s if acked_s <= at_s else next_whole_s(acked_s)


async def fly(
    vehicle: Vehicle, opts: StepOptions, monitor: FlightMonitor, progress: Progress, record: dict[str, Any]
) -> None:
    """The flight itself; any failure raises a :class:`GcsError` with the one-line reason."""
    await vehicle.connection.wait_vehicle(None)
    progress.note(f"vehicle {vehicle.connection.vehicle_sysid} heard on {opts.connect}")
    monitor.stage = "waiting for the home position"
    home = await wait_home(vehicle)
    monitor.items = takeoff_mission(home, opts.alt_m)
    monitor.stage = "waiting for the pre-arm checks"
    progress.note("waiting for the pre-arm checks")
    await wait_prearm(vehicle)
    monitor.stage = "choosing the controller"
    record["controller"] = await choose_controller(vehicle, opts.controller)
    record["launch_grid_s"] = await set_grid(vehicle, "MIS_LAUNCH_GRID", opts.start_at_s, progress)
    step: dict[str, Any] = record["step"]
    step["mode_grid_s"] = await set_grid(vehicle, "COM_MODE_GRID", opts.start_at_s, progress)
    monitor.stage = "uploading the mission"
    await vehicle.mission.upload(monitor.items)
    difference = mission_difference(monitor.items, await vehicle.mission.download())
    if difference is not None:
        raise MissionMismatchError(f"mission verification failed: {difference}")
    progress.note(
        f"takeoff to {opts.alt_m:g} m uploaded and verified, controller {record['controller']}; step "
        f"{opts.size:g} {UNITS[opts.axis]} {opts.axis} {opts.hover_s} s after the climb, held {opts.hold_s} s"
    )
    with vehicle.connection.subscribe(*MONITOR_TYPES) as inbox:
        await launch(vehicle, monitor, progress, opts.start_at_s, record)
        climb_s = opts.start_at_s if opts.start_at_s > 0 else record["start_acked_vehicle_time_s"]
        step["step_at_s"] = climb_s + opts.hover_s
        step["land_at_s"] = step["step_at_s"] + opts.hold_s
        script = asyncio.ensure_future(_step_and_land(vehicle, monitor, progress, opts, step))

        def unfinished() -> str | None:
            return None if script.done() else f"{monitor.stage} (the step was not flown)"

        watcher = asyncio.ensure_future(watch_until_landed(vehicle, monitor, progress, inbox, unfinished))
        try:
            done, _ = await asyncio.wait({script, watcher}, return_when=asyncio.FIRST_EXCEPTION)
            for task in done:
                if (exc := task.exception()) is not None:
                    raise exc
            await watcher
        finally:
            for task in (script, watcher):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, GcsTimeoutError):
                    await task
    progress.note("step flown: landed and disarmed")


async def fly_and_log(opts: StepOptions, progress: Progress) -> Outcome:
    """Fly the step with logging; summary (and plots, unless interrupted or ``--no-plots``) are written
    whatever the outcome (:func:`gcs.flight.fly_and_log`)."""
    monitor = FlightMonitor([])

    async def flown(vehicle: Vehicle, record: dict[str, Any], _csv_log: TelemetryCsv) -> None:
        record["step"] = _settings(opts)
        await fly(vehicle, opts, monitor, progress, record)

    return await fly_and_log_with(
        opts, (), monitor, progress, flown,
        lambda record, outcome, started_at, wall_s: write_results(opts, record, outcome, started_at, wall_s),
        SUCCESS,
    )


def _settings(opts: StepOptions) -> dict[str, Any]:
    return {
        "axis": opts.axis, "size": opts.size, "unit": UNITS[opts.axis], "alt_m": opts.alt_m,
        "hover_s": opts.hover_s, "hold_s": opts.hold_s,
    }


def write_results(
    opts: StepOptions, record: dict[str, Any], outcome: Outcome, started_at: str, wall_s: float
) -> list[str]:
    """summary.json (always) and the figures (unless interrupted); returns the file names in the folder."""
    log = read_flight_csv(opts.out_dir / "telemetry.csv")
    step = record.get("step", _settings(opts))
    window = None
    if "step_time_s" in step and "land_time_s" in step:
        window = StepWindow(opts.axis, opts.size, step["step_time_s"], step["land_time_s"])
    truth, est = truth_and_estimate(log)
    metrics = {
        "armed_time_s": armed_time_s(log),
        **step_metrics(log, window),
        **estimator_error_metrics(log, truth, est),
        **solver_counts(log),
    }
    if opts.plots and outcome.status != EXIT_INTERRUPTED and len(log) > 1:
        controller = record["controller"]
        run = Run(label_of(controller), log, 0.0, opts.alt_m, controller)
        write_figures([run], opts.out_dir, TIME_SERIES_FIGURES)
        if window is not None:
            write_step_figure(run, window, opts.out_dir / STEP_FIGURE)
    summary = summary_of(opts, record, outcome, started_at, wall_s, log, ("step", step), metrics)
    return write_summary_listing(opts.out_dir, summary)
