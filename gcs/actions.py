"""The everyday commands (status, mission, param, arm/disarm/takeoff/land/rtl, signing), built on
:mod:`gcs.client`.

Each takes an open :class:`Vehicle` and prints what the user needs; failures raise
:class:`gcs.client.GcsError` for the command line to report.
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

from flightkit.home import home_from_message
from flightkit.signing import is_no_key
from gcs.client import GcsError, GcsTimeoutError, MissionItem, Vehicle
from gcs.client.errors import enum_name
from gcs.client.modes import FlightMode
from gcs.client.params import Param
from gcs.client.telemetry import (
    UINT16_MAX,
    Health,
    MissionProgress,
    from_global_position,
    from_heartbeat,
    from_local_position,
    from_mission_current,
    from_sys_status,
    landed_state_name,
)
from gcs.progress import Progress
from gcs.wpl import write_wpl

STATUS_TYPES = ("SYS_STATUS", "EXTENDED_SYS_STATE", "LOCAL_POSITION_NED", "HOME_POSITION", "MISSION_CURRENT")
STATUS_GATHER_S = 3.0
POSITION_WAIT_S = 3.0


async def _gather(vehicle: Vehicle, types: tuple[str, ...], within_s: float) -> None:
    """Wait until the newest message of each of ``types`` is known, or ``within_s`` passed."""
    deadline = time.monotonic() + within_s
    latest = vehicle.connection.latest
    while any(t not in latest for t in types) and time.monotonic() < deadline:
        await asyncio.sleep(0.05)


def status_lines(vehicle: Vehicle) -> list[str]:
    """What ``gcs status`` prints, from the newest messages."""
    latest = vehicle.connection.latest
    beat = latest["HEARTBEAT"]
    status = from_heartbeat(beat)
    kind = enum_name("MAV_TYPE", beat.type).removeprefix("MAV_TYPE_")
    lines = [f"vehicle   {vehicle.connection.vehicle_sysid}/{vehicle.connection.vehicle_compid} {kind}"]
    landed = landed_state_name(latest["EXTENDED_SYS_STATE"]) if "EXTENDED_SYS_STATE" in latest else "?"
    lines.append(f"mode      {status.mode}  {'armed' if status.armed else 'disarmed'}  landed state {landed}")
    if "SYS_STATUS" in latest:
        health = from_sys_status(latest["SYS_STATUS"])
        prearm = "ok" if health.prearm_ok else "not passed"
        lines.append(f"pre-arm   {prearm}  battery {_battery(health)}")
    if "LOCAL_POSITION_NED" in latest:
        p = from_local_position(latest["LOCAL_POSITION_NED"])
        lines.append(
            f"position  N {p.north_m:.2f}  E {p.east_m:.2f}  D {p.down_m:.2f} m  "
            f"velocity {p.vn_mps:.2f} {p.ve_mps:.2f} {p.vd_mps:.2f} m/s  t {p.time_s:.1f} s"
        )
    if "HOME_POSITION" in latest:
        h = home_from_message(latest["HOME_POSITION"])
        lines.append(f"home      {h.lat_deg:.7f}, {h.lon_deg:.7f}, {h.alt_amsl_m:.2f} m AMSL")
    if "MISSION_CURRENT" in latest:
        m = from_mission_current(latest["MISSION_CURRENT"])
        lines.append(f"mission   {_mission(m)}")
    return lines


def _battery(health: Health) -> str:
    """``12.60 V 80 %``, what of it the vehicle sends (``-`` for neither)."""
    parts = [f"{health.battery_voltage_v:.2f} V"] if health.battery_voltage_v is not None else []
    parts += [f"{health.battery_remaining_pct} %"] if health.battery_remaining_pct is not None else []
    return " ".join(parts) or "-"


def _mission(m: MissionProgress) -> str:
    """``item 3/7  ACTIVE``; ``none`` for MISSION_CURRENT total UINT16_MAX (no mission on the vehicle),
    no total for 0 (not reported)."""
    if m.total == UINT16_MAX:
        return "none"
    of_total = f"/{m.total}" if m.total else ""
    return f"item {m.current_seq + 1}{of_total}  {m.state_name}"


def status_line(vehicle: Vehicle) -> str:
    """One-line form of the status for ``--watch``."""
    latest = vehicle.connection.latest
    status = from_heartbeat(latest["HEARTBEAT"])
    parts = [str(status.mode), "armed" if status.armed else "disarmed"]
    if "EXTENDED_SYS_STATE" in latest:
        parts.append(landed_state_name(latest["EXTENDED_SYS_STATE"]).lower())
    if "LOCAL_POSITION_NED" in latest:
        p = from_local_position(latest["LOCAL_POSITION_NED"])
        parts.append(f"N {p.north_m:6.2f} E {p.east_m:6.2f} alt {-p.down_m:5.2f} m  t {p.time_s:.1f} s")
    if "MISSION_CURRENT" in latest:
        m = from_mission_current(latest["MISSION_CURRENT"])
        parts.append(f"mission {_mission(m)}")
    if vehicle.connection.link_lost:
        parts.append("LINK LOST")
    return "  ".join(parts)


async def status(vehicle: Vehicle, watch: bool) -> None:
    """Print the vehicle's state once, or keep one line updated until interrupted."""
    await _gather(vehicle, STATUS_TYPES, STATUS_GATHER_S)
    if not watch:
        print("\n".join(status_lines(vehicle)))
        return
    progress = Progress()
    try:
        while True:
            progress.update(status_line(vehicle))
            await asyncio.sleep(0.1)
    finally:
        progress.finish()


async def mission_upload(vehicle: Vehicle, items: list[MissionItem], path: Path) -> None:
    """Upload the items read from the WPL file at ``path``."""
    await vehicle.mission.upload(items)
    print(f"uploaded {len(items)} items from {path}")


async def mission_download(vehicle: Vehicle, path: Path) -> None:
    """Download the mission into a QGC WPL 110 file."""
    items = await vehicle.mission.download()
    try:
        write_wpl(path, items)
    except OSError as exc:  # the folder was checked before the download; the file itself may not be writable
        raise GcsError(f"downloaded {len(items)} items but cannot write {path}: {exc.strerror}") from None
    print(f"downloaded {len(items)} items to {path}")


async def mission_clear(vehicle: Vehicle) -> None:
    """Delete the vehicle's mission."""
    await vehicle.mission.clear()
    print("mission cleared")


def _value(param: Param) -> str:
    return str(int(param.value)) if param.is_int else f"{param.value:g}"


async def param_list(vehicle: Vehicle) -> None:
    """Print every parameter, one per line."""
    params = await vehicle.params.list_all()
    width = max((len(p.name) for p in params), default=0)
    for p in params:
        print(f"{p.name:<{width}}  {_value(p)}")


async def param_get(vehicle: Vehicle, name: str) -> None:
    """Print one parameter."""
    print(f"{name} = {_value(await vehicle.params.get(name))}")


async def param_set(vehicle: Vehicle, name: str, value: float) -> None:
    """Set one parameter and print the value the vehicle now holds."""
    print(f"{name} = {_value(await vehicle.params.set(name, value))}")


async def arm(vehicle: Vehicle) -> None:
    """Arm."""
    await vehicle.commands.arm()
    print("armed")


async def disarm(vehicle: Vehicle, force: bool) -> None:
    """Disarm."""
    await vehicle.commands.disarm(force)
    print("disarmed")


async def takeoff(vehicle: Vehicle, alt_m: float) -> None:
    """Take off where the vehicle is, to ``alt_m`` above home."""
    await _gather(vehicle, ("GLOBAL_POSITION_INT",), POSITION_WAIT_S)
    position = vehicle.connection.latest.get("GLOBAL_POSITION_INT")
    if position is None:
        raise GcsTimeoutError(f"no GLOBAL_POSITION_INT within {POSITION_WAIT_S:g} s: position unknown")
    here = from_global_position(position)
    await vehicle.commands.takeoff(alt_m, here.lat_deg, here.lon_deg)
    print(f"taking off to {alt_m:g} m")


async def mission_start(vehicle: Vehicle) -> None:
    """Start the uploaded mission from its first item (MAV_CMD_MISSION_START; the vehicle arms first
    if it is disarmed, as PX4)."""
    await vehicle.commands.start_mission()
    print("mission started")


async def set_mode(vehicle: Vehicle, mode: FlightMode) -> None:
    """Switch to ``mode`` (DO_SET_MODE)."""
    await vehicle.commands.set_mode(mode)
    print(f"mode {mode}")


async def land(vehicle: Vehicle) -> None:
    """Land where the vehicle is."""
    await vehicle.commands.land()
    print("landing")


async def rtl(vehicle: Vehicle) -> None:
    """Return to home and land."""
    await vehicle.commands.return_to_launch()
    print("returning to launch")


async def signing_setup(vehicle: Vehicle, key: bytes) -> None:
    """Give the vehicle ``key`` (SETUP_SIGNING; all zero: remove signing) and check that it took it."""
    await vehicle.signing.setup(key)
    if is_no_key(key):
        print("signing removed")
    else:
        print("signing key set: use --signing-key-file with it from now on")
