"""MAVProxy 1.8 as the ground station of the real stack: waypoints, a parameter, arming, modes.

MAVProxy runs without a console, its command line fed on standard input as an operator types it.
``--cmd "..."`` (with ``--non-interactive`` or ``--daemon``) does not do here: MAVProxy runs those
commands before its main loop has read a single packet, and a ``udpin`` link does not know where to
send until the vehicle has been heard, so the mission upload and the parameter requests would go
nowhere. What MAVProxy prints is checked, and so is the autopilot's side, through the project's client
on the API link (MAVProxy holds the GCS link).

A REAL32 parameter (NAV_ACC_RAD) is read: INT32 parameters travel bytewise as PX4 sends them, which
MAVProxy decodes only for MAV_AUTOPILOT_PX4 (docs/mavlink.md, "Parameter encoding"). For the same
reason MAVProxy's ``mode NAME`` uses ArduCopter's mode numbers (``mode AUTO`` sends 3, which is PX4's
POSCTL); PX4 modes are set with ``long DO_SET_MODE 1 MAIN SUB`` and the mission with ``long MISSION_START``.

MAVProxy's own signing commands (``signing setup``, ``signing key``, ``signing remove``) are run against
the autopilot too; the project's client, holding the same key, checks the vehicle's side.
"""

from __future__ import annotations

import asyncio
import hashlib
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from flightkit.transport import mavlink
from gcs.client import FlightMode, Vehicle, connect
from gcs.client.telemetry import VehicleStatus, from_heartbeat
from launcher.stack import Stack
from tests.e2e.live import PLANT_HOME, ExternalProcess, first, leftover_processes

pytestmark = [pytest.mark.interop, pytest.mark.timeout(120)]
MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
LAT, LON, _ = PLANT_HOME
# index current frame command p1 p2 p3 p4 lat lon alt autocontinue (frame 3: GLOBAL_RELATIVE_ALT)
MISSION = [
    (0, 0, 3, 22, 0, 0, 0, 0, LAT, LON, 5.0, 1),
    (1, 0, 3, 16, 2, 0.5, 0, 0, LAT + 0.00009, LON, 5.0, 1),
    (2, 0, 3, 16, 0, 0.5, 0, 0, LAT + 0.00009, LON + 0.00013, 5.0, 1),
    (3, 0, 3, 21, 0, 0, 0, 0, LAT, LON, 0.0, 1),
]
STEP_S = 15.0


def write_mission(path: Path) -> None:
    """The mission as a QGC WPL 110 file, as MAVProxy or QGroundControl would save it."""
    lines = ["QGC WPL 110", *("\t".join(str(f) for f in item) for item in MISSION)]
    path.write_text("\n".join(lines) + "\n")


async def status(vehicle: Vehicle, accept: Callable[[VehicleStatus], bool]) -> VehicleStatus:
    """The autopilot's side: the first HEARTBEAT whose armed state and mode ``accept`` takes."""
    return await first(vehicle.telemetry.status(), accept, STEP_S, "the expected armed state and mode")


def test_mavproxy_loads_lists_waypoints_sets_a_parameter_arms_and_sets_modes(tmp_path: Path) -> None:
    mission_file = tmp_path / "square.txt"
    write_mission(mission_file)

    async def scenario() -> None:
        async with Stack(tmp_path / "run", speed=0) as stack, connect(stack.api_url, timeout_s=30) as vehicle:
            argv = [str(MAVPROXY), "--master", stack.gcs_url, "--no-state"]
            async with ExternalProcess(argv, tmp_path / "mavproxy.log", cwd=tmp_path) as mavproxy:
                await mavproxy.expect(r"Detected vehicle 1:1 on link 0", 30)

                # waypoints: load the file, then list what the vehicle holds
                await mavproxy.send(f"wp load {mission_file}")
                await mavproxy.expect(rf"Sent all {len(MISSION)} waypoints", STEP_S)
                await mavproxy.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", STEP_S)
                stored = await vehicle.mission.download()
                assert [(it.frame, it.command) for it in stored] == [(m[2], m[3]) for m in MISSION]
                assert [(it.x, it.y, it.z) for it in stored] == [
                    (round(m[8] * 1e7), round(m[9] * 1e7), m[10]) for m in MISSION
                ]
                await mavproxy.send("wp list")
                await mavproxy.expect(rf"Requesting {len(MISSION)} waypoints", STEP_S)
                for item in MISSION:
                    line = await mavproxy.expect(r"(\d+) (\d+) (\S+) (\S+) (\S+) p1=(\S+) p2=(\S+)", STEP_S)
                    command, frame, lat, lon, alt, p1, p2 = line.groups()
                    assert (int(command), int(frame)) == (item[3], item[2])
                    assert abs(float(lat) - item[8]) < 1e-7 and abs(float(lon) - item[9]) < 1e-7
                    assert (float(alt), float(p1), float(p2)) == (item[10], item[4], item[5])

                # a REAL32 parameter: read, set, and a value out of range refused with the reason shown
                await mavproxy.send("param fetch NAV_ACC_RAD")
                assert float((await mavproxy.expect(r"NAV_ACC_RAD = (\S+)", STEP_S)).group(1)) == 0.5
                await mavproxy.send("param set NAV_ACC_RAD 1.5")
                await first(
                    vehicle.telemetry.messages("PARAM_VALUE"),
                    lambda m: m.param_id == "NAV_ACC_RAD" and m.param_value == 1.5,
                    STEP_S, "NAV_ACC_RAD = 1.5",
                )
                assert (await vehicle.params.get("NAV_ACC_RAD")).value == 1.5
                await mavproxy.send("param set NAV_ACC_RAD 1000")
                await mavproxy.expect(r"refused NAV_ACC_RAD: 1000 out of range", STEP_S)
                assert (await vehicle.params.get("NAV_ACC_RAD")).value == 1.5

                # arming (once the vehicle is ready), the mission started, a PX4 mode set with `long`;
                # unthrottled, the 1 Hz heartbeat awaited after arming spans ~10 s of simulated time,
                # COM_DISARM_PRFLT's default: the operator's pace is not simulated, so it is turned off
                await vehicle.params.set("COM_DISARM_PRFLT", -1.0)
                await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, 60, "pre-arm checks passed")
                await mavproxy.send("arm throttle")
                await mavproxy.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", STEP_S)
                assert (await status(vehicle, lambda s: s.armed)).mode == FlightMode.from_name("AUTO.LOITER")
                await mavproxy.send("long MISSION_START")
                await mavproxy.expect(r"COMMAND_ACK: MISSION_START: ACCEPTED", STEP_S)
                await status(vehicle, lambda s: s.mode == FlightMode.from_name("AUTO.MISSION"))
                await first(vehicle.telemetry.landed_state(), lambda s: s != "ON_GROUND", STEP_S, "lift-off")
                await mavproxy.send("long DO_SET_MODE 1 4 6")  # custom mode enabled, AUTO, LAND
                await mavproxy.expect(r"COMMAND_ACK: DO_SET_MODE: ACCEPTED", STEP_S)
                await status(vehicle, lambda s: s.mode == FlightMode.from_name("AUTO.LAND"))
                # landed, it disarms by itself
                await mavproxy.expect(r"DISARMED", 60)
                assert not (await status(vehicle, lambda s: not s.armed)).armed
                assert vehicle.connection.latest["HEARTBEAT"].type == mavlink.MAV_TYPE_QUADROTOR
            assert mavproxy.process is not None and mavproxy.process.returncode is not None

    asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []


def test_mavproxy_signing_setup_key_and_remove_work_with_the_autopilot(tmp_path: Path) -> None:
    passphrase = "correct-horse-battery-staple"
    key = hashlib.sha256(passphrase.encode()).digest()  # what MAVProxy makes of a passphrase

    async def nav_acc_rad(vehicle: Vehicle, value: float) -> None:
        await first(
            vehicle.telemetry.messages("PARAM_VALUE"),
            lambda m: m.param_id == "NAV_ACC_RAD" and m.param_value == value,
            STEP_S, f"NAV_ACC_RAD = {value}",
        )

    async def scenario() -> None:
        async with Stack(tmp_path / "run", speed=0) as stack:
            argv = [str(MAVPROXY), "--master", stack.gcs_url, "--no-state"]
            async with ExternalProcess(argv, tmp_path / "mavproxy.log", cwd=tmp_path) as mavproxy:
                await mavproxy.expect(r"Detected vehicle 1:1 on link 0", 30)
                # MAVProxy's `signing setup` keys the vehicle (SETUP_SIGNING, unsigned: it had no key)
                await mavproxy.send(f"signing setup {passphrase}")
                await mavproxy.expect(r"Setup signing key", STEP_S)
                async with connect(stack.api_url, timeout_s=30, signing_key=key) as vehicle:
                    await first(vehicle.telemetry.messages("HEARTBEAT"), lambda m: m.get_signed(), STEP_S,
                                "a heartbeat signed with MAVProxy's key")
                    # and what MAVProxy now signs is taken
                    await mavproxy.send("param fetch NAV_ACC_RAD")
                    await mavproxy.expect(r"NAV_ACC_RAD = 0.5", STEP_S)
                    await mavproxy.send("param set NAV_ACC_RAD 1.5")
                    await nav_acc_rad(vehicle, 1.5)

            # a MAVProxy without the key is not obeyed; `signing key` (no SETUP_SIGNING) makes it so
            async with ExternalProcess(argv, tmp_path / "mavproxy-2.log", cwd=tmp_path) as mavproxy:
                await mavproxy.expect(r"Detected vehicle 1:1 on link 0", 30)
                async with connect(stack.api_url, timeout_s=30, signing_key=key) as vehicle:
                    await vehicle.params.set("COM_DISARM_PRFLT", -1.0)
                    await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, 60, "pre-arm checks")
                    since = len(mavproxy.lines)
                    await mavproxy.send("arm throttle")
                    await asyncio.sleep(3.0)
                    assert not any("COMMAND_ACK" in line for line in mavproxy.lines[since:])
                    assert not from_heartbeat(vehicle.connection.latest["HEARTBEAT"]).armed
                    await mavproxy.send(f"signing key {passphrase}")
                    await mavproxy.expect(r"Setup signing key", STEP_S)
                    await mavproxy.send("arm throttle")
                    await mavproxy.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", STEP_S)
                    await status(vehicle, lambda s: s.armed)
                    await mavproxy.send("disarm")
                    await mavproxy.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", STEP_S)
                    await status(vehicle, lambda s: not s.armed)
                    # `signing remove`: a signed all-zero key, and the vehicle stops signing
                    await mavproxy.send("signing remove")
                    await mavproxy.expect(r"Removed signing", STEP_S)
                    await first(
                        vehicle.telemetry.messages("HEARTBEAT"),
                        lambda m: not m.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED,
                        STEP_S, "an unsigned heartbeat",
                    )
                await asyncio.sleep(0)  # asyncio releases the closed socket's port on the next loop turn
                async with connect(stack.api_url, timeout_s=30) as vehicle:  # no key, as the vehicle now
                    await mavproxy.send("param fetch NAV_ACC_RAD")  # unsigned, and answered again
                    await mavproxy.expect(r"NAV_ACC_RAD = 1.5", STEP_S)
                    await mavproxy.send("param set NAV_ACC_RAD 3.5")
                    await nav_acc_rad(vehicle, 3.5)

    asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
