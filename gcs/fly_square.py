"""``gcs fly-square``: fly the square mission once, log it, and say whether it worked.

Wait for the vehicle and its pre-arm checks, optionally choose the controller (CTRL_TYPE) and the
reference's horizontal acceleration and jerk limits (MPC_ACC_HOR, MPC_JERK_AUTO: an aggressive square
flies faster legs only if the reference may also accelerate harder), upload takeoff → DO_CHANGE_SPEED
→ the square's corners (north, then east, back to home) → land, verify by download, arm, start, follow
the flight live, and succeed only once the mission completed and the vehicle landed and disarmed. Logs
go to the output folder as they come; summary and plots (unless ``--no-plots``) at the end. What every
fly-* command shares is :mod:`gcs.flight`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flightkit.controllers import label_of
from flightkit.home import Home
from gcs.client import Vehicle
from gcs.client.errors import MissionMismatchError
from gcs.csvlog import read_flight_csv
from gcs.flight import (
    DEFAULT_START_AT_S,
    EXIT_INTERRUPTED,
    MONITOR_TYPES,
    Outcome,
    choose_controller,
    launch,
    set_grid,
    summary_of,
    wait_home,
    wait_prearm,
    watch_until_landed,
    write_summary_listing,
)
from gcs.flight import fly_and_log as fly_and_log_with
from gcs.metrics import flight_metrics, square_corners_ne
from gcs.monitor import FlightMonitor
from gcs.plots import Run, write_figures
from gcs.progress import Progress
from gcs.square import PHASES, mission_difference, square_mission

SUCCESS = "mission complete, landed and disarmed"
REFERENCE_LIMIT_PARAMS = {"acc_mps2": "MPC_ACC_HOR", "jerk_mps3": "MPC_JERK_AUTO"}
"""The reference's limits ``--acc`` and ``--jerk`` set (PX4's names), by their summary.json key."""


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
    acc_mps2: float | None = None  # the reference's horizontal acceleration limit; None: the vehicle's
    jerk_mps3: float | None = None  # the reference's horizontal jerk limit; None: the vehicle's

    def reference_limits(self) -> dict[str, float]:
        """The limits to set before the flight, by :data:`REFERENCE_LIMIT_PARAMS` key."""
        given = {"acc_mps2": self.acc_mps2, "jerk_mps3": self.jerk_mps3}
        return {key: value for key, value in given.items() if value is not None}


async def _set_reference_limits(vehicle: Vehicle, limits: dict[str, float]) -> dict[str, float]:
    """Set the reference's limits ``limits`` (keys of :data:`REFERENCE_LIMIT_PARAMS`); returns the values
    the vehicle echoed. A vehicle without the parameter, or refusing the value, fails the flight."""
    echoed = {}
    for key, value in limits.items():
        echoed[key] = (await vehicle.params.set(REFERENCE_LIMIT_PARAMS[key], value)).value
    return echoed


async def _follow(
    vehicle: Vehicle, monitor: FlightMonitor, progress: Progress, start_at_s: float, record: dict[str, Any]
) -> None:
    """Arm, start the mission at ``start_at_s`` of vehicle time, and show progress until the vehicle is
    disarmed on the ground with the mission done."""
    with vehicle.connection.subscribe(*MONITOR_TYPES) as inbox:
        await launch(vehicle, monitor, progress, start_at_s, record)
        monitor.stage = "flying the mission"

        def unfinished() -> str | None:
            if monitor.mission_done:
                return None
            return f"the mission completed (item {monitor.current_seq + 1}/{len(monitor.items)})"

        await watch_until_landed(vehicle, monitor, progress, inbox, unfinished)


async def fly(
    vehicle: Vehicle,
    opts: SquareOptions,
    monitor: FlightMonitor,
    progress: Progress,
    record: dict[str, Any],
    on_mission_home: Callable[[Home], None] = lambda home: None,
) -> None:
    """The flight itself; any failure raises a :class:`GcsError` with the one-line reason.
    ``on_mission_home`` is told the home the square's items are placed around."""
    await vehicle.connection.wait_vehicle(None)
    progress.note(f"vehicle {vehicle.connection.vehicle_sysid} heard on {opts.connect}")
    monitor.stage = "waiting for the home position"
    home = await wait_home(vehicle)
    monitor.items = square_mission(home, opts.side_m, opts.alt_m, opts.speed_mps)
    on_mission_home(home)
    monitor.stage = "waiting for the pre-arm checks"
    progress.note("waiting for the pre-arm checks")
    await wait_prearm(vehicle)
    monitor.stage = "choosing the controller"
    record["controller"] = await choose_controller(vehicle, opts.controller)
    record["reference_limits"] = await _set_reference_limits(vehicle, opts.reference_limits())
    record["launch_grid_s"] = await set_grid(vehicle, "MIS_LAUNCH_GRID", opts.start_at_s, progress)
    monitor.stage = "uploading the mission"
    await vehicle.mission.upload(monitor.items)
    monitor.stage = "verifying the mission"
    difference = mission_difference(monitor.items, await vehicle.mission.download())
    if difference is not None:
        raise MissionMismatchError(f"mission verification failed: {difference}")
    limits = "".join(
        f", {REFERENCE_LIMIT_PARAMS[key]} {value:g}" for key, value in record["reference_limits"].items()
    )
    progress.note(
        f"mission of {len(monitor.items)} items uploaded and verified, controller {record['controller']}"
        f"{limits}, home {home.lat_deg:.6f}, {home.lon_deg:.6f}"
    )
    await _follow(vehicle, monitor, progress, opts.start_at_s, record)
    progress.note("mission complete: landed and disarmed")


async def fly_and_log(opts: SquareOptions, progress: Progress) -> Outcome:
    """Fly the square with logging; summary (and plots, unless interrupted or ``--no-plots``) are
    written whatever the outcome (:func:`gcs.flight.fly_and_log`); telemetry.csv measures the estimate
    from the home the square's items were placed around."""
    monitor = FlightMonitor([], PHASES, square_corners_ne(opts.side_m))
    return await fly_and_log_with(
        opts, PHASES, monitor, progress,
        lambda vehicle, record, log: fly(vehicle, opts, monitor, progress, record, log.set_path_origin),
        lambda record, outcome, started_at, wall_s: write_results(opts, record, outcome, started_at, wall_s),
        SUCCESS,
    )


def write_results(
    opts: SquareOptions, record: dict[str, Any], outcome: Outcome, started_at: str, wall_s: float
) -> list[str]:
    """summary.json (always) and the figures (unless interrupted); returns the file names in the folder."""
    log = read_flight_csv(opts.out_dir / "telemetry.csv")
    metrics = flight_metrics(log, opts.side_m, opts.alt_m)
    if opts.plots and outcome.status != EXIT_INTERRUPTED and len(log) > 1:
        controller = record["controller"]
        write_figures([Run(label_of(controller), log, opts.side_m, opts.alt_m, controller)], opts.out_dir)
    square = {
        "side_m": opts.side_m, "alt_m": opts.alt_m, "speed_mps": opts.speed_mps,
        **dict.fromkeys(REFERENCE_LIMIT_PARAMS), **record.get("reference_limits", {}),
    }
    summary = summary_of(opts, record, outcome, started_at, wall_s, log, ("square", square), metrics)
    return write_summary_listing(opts.out_dir, summary)
