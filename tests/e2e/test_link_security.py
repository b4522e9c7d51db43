"""Links only their owners can drive, end to end: the real plant and autopilot, a keyed ground station
(the project's client) and a plain pymavlink peer that sends what an attacker on the port would.

- A keyed vehicle refuses unsigned, wrongly signed and replayed PARAM_SET, arm and disarm, counts
  them in SYS_STATUS, takes the same messages signed, signs its telemetry, and keeps its key over a
  restart; with SYSID_ENFORCE even a key holder with another system id is not heard.
- Spoofed HIL traffic from a third address during the square changes nothing.
- 100,000 commands from ever new source ids during a hover leave the autopilot's memory where it was
  and the vehicle where it was.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import socket
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from flightkit.addresses import parse_link
from flightkit.signing import Signing
from flightkit.transport import MavlinkUdp, mavlink
from gcs.client import MissionItem, Vehicle, connect
from launcher.stack import Stack
from tests.e2e.live import first, leftover_processes, rss_bytes, truth_ned_m, udp_ports_of
from tests.e2e.test_gcs_fly_square import TRACKING_TARGETS_M, fly_square_args
from tests.packets import packed, signature_timestamp

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(400)]
KEY = hashlib.sha256(b"links only their owners drive").digest()
OTHER_KEY = bytes([7] * 32)
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
STEP_S = 60.0
PEER_LINK_ID = 5  # the raw peer's own signing stream, apart from the client's (link id 0)


def param_set(value: float) -> mavlink.MAVLink_param_set_message:
    return mavlink.MAVLink_param_set_message(1, 1, b"NAV_ACC_RAD", value, mavlink.MAV_PARAM_TYPE_REAL32)


def arm_disarm(arm: bool) -> mavlink.MAVLink_command_long_message:
    force = 0 if arm else 21196  # a disarm that works in the air
    return mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0 if arm else 0.0, force, 0, 0, 0, 0, 0
    )


async def next_message(link: MavlinkUdp, accept: Callable[[mavlink.MAVLink_message], bool], timeout_s: float):
    """The next message ``link`` receives that ``accept`` takes."""
    async with asyncio.timeout(timeout_s):
        while not accept(msg := await link.recv()):
            pass
    return msg


def armed(vehicle: Vehicle) -> bool:
    return bool(vehicle.connection.latest["HEARTBEAT"].base_mode & ARMED)


async def heartbeats_show(vehicle: Vehicle, is_armed: bool, within_s: float = 10) -> None:
    await first(vehicle.telemetry.status(), lambda s: s.armed == is_armed, within_s, f"armed = {is_armed}")


async def stays(vehicle: Vehicle, is_armed: bool, name: str, value: float) -> None:
    """After the vehicle had time to act on what was sent, it is still armed (or not) and still holds
    ``value`` in ``name``."""
    await asyncio.sleep(1.0)
    assert armed(vehicle) == is_armed
    assert (await vehicle.params.get(name)).value == value


def test_a_keyed_vehicle_obeys_only_signed_messages_and_keeps_its_key_over_a_restart(tmp_path: Path) -> None:
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    run_dir = tmp_path / "run"
    signer = Signing(KEY)

    async def keyed_session() -> int:
        stack_args = {"speed": 0, "autopilot_args": ["--signing-key-file", str(key_file)]}
        async with Stack(run_dir, **stack_args) as stack:
            peer = await MavlinkUdp.open(parse_link(stack.api_url), 255, 190)  # no key: hears all as sent
            try:
                async with connect(stack.gcs_url, timeout_s=30, signing_key=KEY) as vehicle:
                    # telemetry arrives signed with the key, on every link
                    for kind in ("HEARTBEAT", "ATTITUDE", "SYS_STATUS"):
                        msg = await next_message(peer, lambda m, kind=kind: m.get_type() == kind, STEP_S)
                        assert signer.signature_matches(msg.get_msgbuf()), kind
                    assert (await vehicle.params.set("COM_DISARM_PRFLT", -1.0)).value == -1.0
                    await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks")

                    # unsigned and wrongly signed PARAM_SET and arm: refused
                    for key in (None, OTHER_KEY):
                        peer.write(packed(param_set(2.0), key))
                        peer.write(packed(arm_disarm(True), key))
                    await stays(vehicle, False, "NAV_ACC_RAD", 0.5)

                    # signed ones are taken; replayed ones are not
                    recorded_set = packed(param_set(2.0), KEY, link_id=PEER_LINK_ID)
                    peer.write(recorded_set)
                    await first(vehicle.telemetry.messages("PARAM_VALUE"), lambda m: m.param_value == 2.0, 10,
                                "NAV_ACC_RAD = 2")
                    assert (await vehicle.params.set("NAV_ACC_RAD", 0.5)).value == 0.5
                    peer.write(recorded_set)
                    await stays(vehicle, False, "NAV_ACC_RAD", 0.5)

                    recorded_arm = packed(arm_disarm(True), KEY, link_id=PEER_LINK_ID)
                    peer.write(recorded_arm)
                    await heartbeats_show(vehicle, True)
                    recorded_disarm = packed(arm_disarm(False), KEY, link_id=PEER_LINK_ID)
                    peer.write(recorded_disarm)
                    await heartbeats_show(vehicle, False)
                    peer.write(recorded_arm)  # replayed arm
                    await stays(vehicle, False, "NAV_ACC_RAD", 0.5)
                    await vehicle.commands.arm()  # the keyed station arms
                    for disarm in (recorded_disarm, packed(arm_disarm(False), None),
                                   packed(arm_disarm(False), OTHER_KEY)):
                        peer.write(disarm)  # replayed, unsigned, wrongly signed
                    await stays(vehicle, True, "NAV_ACC_RAD", 0.5)
                    await vehicle.commands.disarm()

                    # the refusals are counted where a ground station sees them
                    refused = 2 * 2 + 1 + 1 + 3
                    status = await first(vehicle.telemetry.messages("SYS_STATUS"),
                                         lambda m: m.errors_count1 >= refused, 10, "SYS_STATUS errors_count1")
                    assert status.errors_count1 == refused

                    # SYSID_ENFORCE: a key holder with another system id is not heard
                    assert (await vehicle.params.set("SYSID_ENFORCE", 1)).value == 1
                    peer.write(packed(arm_disarm(True), KEY, link_id=PEER_LINK_ID, sysid=200))
                    await stays(vehicle, False, "SYSID_ENFORCE", 1)
                    await vehicle.commands.arm()  # the station SYSID_MYGCS names still is
                    await vehicle.commands.disarm()
                    assert (await vehicle.params.set("SYSID_ENFORCE", 0)).value == 0
                heartbeat = await next_message(peer, lambda m: m.get_type() == "HEARTBEAT", 10)
                return signature_timestamp(heartbeat)
            finally:
                peer.close()

    async def after_restart(last_timestamp: int) -> None:
        async with Stack(run_dir, speed=0) as stack:  # the same state folder, no --signing-key-file
            peer = await MavlinkUdp.open(parse_link(stack.api_url), 255, 190)
            try:
                heartbeat = await next_message(peer, lambda m: m.get_type() == "HEARTBEAT", STEP_S)
                assert signer.signature_matches(heartbeat.get_msgbuf())
                assert signature_timestamp(heartbeat) > last_timestamp
                async with connect(stack.gcs_url, timeout_s=30, signing_key=KEY) as vehicle:
                    peer.write(packed(param_set(3.0), None))
                    await stays(vehicle, False, "NAV_ACC_RAD", 0.5)
                    assert (await vehicle.params.set("NAV_ACC_RAD", 3.0)).value == 3.0
            finally:
                peer.close()

    asyncio.run(after_restart(asyncio.run(keyed_session())))
    assert leftover_processes(tmp_path) == []
    assert "signing: on (signing.json)" in (run_dir / "autopilot.log").read_text()


async def spoof_hil(plant_port: int, autopilot_pid: int, stop: asyncio.Event) -> dict[str, int]:
    """From a third address: hello to the plant, motors-off answers to any frame it hands out, an
    INJECT_FAILURE of every motor, and HIL_SENSOR frames an hour ahead (and ones an hour back) and an
    empty battery (3 V of 3 cells, 0 % left) to every UDP port of the autopilot."""
    sent = {"to_plant": 0, "to_autopilot": 0, "frames_heard": 0}
    spoofer = await MavlinkUdp.open(parse_link(f"udpout:127.0.0.1:{plant_port}"), 1, 1)
    to_autopilot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    targets = sorted(udp_ports_of(autopilot_pid))
    still_imu = [0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4]  # accel, gyro, mag
    empty_battery = mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, [1000] * 3 + [65535] * 7,
        4000, 2200, -1, 0, 0, mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED, [0] * 4, 0, 0,
    ).pack(spoofer.mav)
    try:
        while not stop.is_set():
            spoofer.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 4)
            motors_off = (mavlink.FAILURE_UNIT_SYSTEM_MOTOR, mavlink.FAILURE_TYPE_OFF, 0, 0, 0, 0, 0)
            spoofer.mav.command_long_send(1, 1, mavlink.MAV_CMD_INJECT_FAILURE, 0, *motors_off)
            for port in targets:
                to_autopilot.sendto(empty_battery, ("127.0.0.1", port))
            for time_us in (3_600_000_000, 1_000):
                frame = mavlink.MAVLink_hil_sensor_message(
                    time_us, *still_imu, 1013.0, 0.0, 0.0, 15.0, 0x1FFF
                ).pack(spoofer.mav)
                spoofer.mav.hil_actuator_controls_send(time_us, [0.0] * 16, ARMED, 1)
                for port in targets:
                    to_autopilot.sendto(frame, ("127.0.0.1", port))
                sent["to_autopilot"] += len(targets)
            sent["to_plant"] += 4
            with contextlib.suppress(TimeoutError):
                while True:  # a frame from the plant: answer it, motors off
                    msg = await spoofer.recv(0.02)
                    if msg.get_type() == "HIL_SENSOR":
                        sent["frames_heard"] += 1
                        spoofer.mav.hil_actuator_controls_send(msg.time_usec, [0.0] * 16, ARMED, 1)
    finally:
        spoofer.close()
        to_autopilot.close()
    return sent


def test_spoofed_hil_traffic_from_a_third_address_changes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "flight"

    async def session() -> tuple[int, dict[str, int]]:
        async with Stack(tmp_path / "run", controller="mpc", seed=0) as stack:
            autopilot = next(c for c in stack.components if c.name == "autopilot")
            assert autopilot.process is not None
            stop = asyncio.Event()
            spoofer = asyncio.create_task(spoof_hil(stack.sim_port, autopilot.process.pid, stop))
            try:
                # lockstep: the flight does not depend on wall time, so a loaded machine may take long
                status = await stack.run_gcs(fly_square_args(out, "mpc", "--seed", "0", "--timeout", "600"))
            finally:
                stop.set()
            return status, await spoofer

    status, sent = asyncio.run(session())
    assert status == 0
    assert sent["to_autopilot"] > 1000 and sent["frames_heard"] == 0
    metrics = json.loads((out / "summary.json").read_text())["metrics"]
    _, _, truth_rmse_m = TRACKING_TARGETS_M["mpc"]
    assert metrics["cross_track_straight_rmse_m"] < truth_rmse_m
    logs = {name: (tmp_path / "run" / f"{name}.log").read_text() for name in ("sitl", "autopilot")}
    assert "peer changes 0," in logs["sitl"] and "one plant serves one autopilot" in logs["sitl"]
    assert "failures injected 0," in logs["sitl"]
    assert "attery emergency" not in logs["autopilot"]  # no warning, no failsafe from the fake pack
    assert "HIL datagram from 127.0.0.1:" in logs["autopilot"]
    assert "went back" not in logs["autopilot"]
    assert leftover_processes(tmp_path) == []


COMMANDS = 100_000
WINDOW = 64  # commands in flight at once: well within the sockets' receive buffers
HOVER_ALT_M = 5.0
HOVER_SETTLE_MS = 5000  # vehicle time after the takeoff before the hover counts as steady


async def flood_commands(url: str, n: int) -> tuple[float, int]:
    """``n`` COMMAND_LONG, each from a source (sysid, compid) or with a command not seen before, as
    fast as the vehicle answers them; (wall seconds taken, ACKs received). One in ten is an arm with a
    bad param1 (a refusal with a reason), the rest unsupported command ids. A window whose ACKs do not
    come within 2 s counts as lost (UDP on a loaded machine) and the flood goes on."""
    answered, lost = [0], 0
    progressed = asyncio.Event()

    def on_message(msg: mavlink.MAVLink_message, _link: MavlinkUdp) -> None:
        if msg.get_type() == "COMMAND_ACK":
            answered[0] += 1
            progressed.set()

    link = await MavlinkUdp.open(parse_link(url), 255, 190, on_message)
    try:
        async with asyncio.timeout(10):
            while link.last_sender is None:  # the vehicle's address, from its telemetry
                await asyncio.sleep(0.05)
        started_s = time.monotonic()
        for i in range(n):
            sysid, compid = 2 + i % 250, (i // 250) % 256
            if i % 10 == 0:
                msg = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 2.0,
                                                           0, 0, 0, 0, 0, 0)
            else:
                unsupported = 40_000 + i // 64_000  # a new command id once the (sysid, compid) pairs run out
                msg = mavlink.MAVLink_command_long_message(1, 1, unsupported, 0, *([0.0] * 7))
            link.write(packed(msg, None, sysid=sysid, compid=compid))
            while i + 1 - answered[0] - lost > WINDOW:
                progressed.clear()
                try:
                    async with asyncio.timeout(2.0):
                        await progressed.wait()
                except TimeoutError:
                    lost = i + 1 - answered[0]
        with contextlib.suppress(TimeoutError):
            while answered[0] < n:
                progressed.clear()
                async with asyncio.timeout(2.0):
                    await progressed.wait()
        return time.monotonic() - started_s, answered[0]
    finally:
        link.close()


def test_a_hundred_thousand_commands_from_new_sources_in_a_hover_leave_memory_and_flight_alone(
    tmp_path: Path,
) -> None:
    async def session() -> dict[str, float]:
        async with Stack(tmp_path / "run", speed=0) as stack:
            autopilot = next(c for c in stack.components if c.name == "autopilot")
            assert autopilot.process is not None
            pid = autopilot.process.pid
            async with connect(stack.gcs_url, timeout_s=30) as vehicle:
                home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
                await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks")
                await vehicle.mission.upload(
                    [MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, HOVER_ALT_M)]
                )
                ground = truth_ned_m(vehicle.connection.latest["HIL_STATE_QUATERNION"])
                await vehicle.commands.arm()
                await vehicle.commands.start_mission()
                await first(vehicle.telemetry.mission_progress(),
                            lambda p: p.state == mavlink.MISSION_STATE_COMPLETE, STEP_S, "the takeoff")
                settled_ms = vehicle.connection.latest["ATTITUDE"].time_boot_ms + HOVER_SETTLE_MS
                await first(vehicle.telemetry.messages("ATTITUDE"), lambda m: m.time_boot_ms > settled_ms,
                            STEP_S, "the hover to settle")
                hover = truth_ned_m(vehicle.connection.latest["HIL_STATE_QUATERNION"])
                assert abs(hover[2] - ground[2] + HOVER_ALT_M) < 0.3
                deviation_m = [0.0]

                async def watch() -> None:
                    async for msg in vehicle.telemetry.messages("HIL_STATE_QUATERNION"):
                        offset = truth_ned_m(msg) - hover
                        deviation_m[0] = max(deviation_m[0], float(np.linalg.norm(offset)))

                watcher = asyncio.create_task(watch())
                rss_before = rss_bytes(pid)
                sim_before_ms = vehicle.connection.latest["ATTITUDE"].time_boot_ms
                flood_s, acks = await flood_commands(stack.api_url, COMMANDS)
                await asyncio.sleep(1.0)
                rss_after = rss_bytes(pid)
                sim_s = (vehicle.connection.latest["ATTITUDE"].time_boot_ms - sim_before_ms) / 1000
                watcher.cancel()
                assert armed(vehicle)
                await vehicle.commands.land()
                await heartbeats_show(vehicle, False, STEP_S)  # landed, it disarms by itself
            return {"rss_before": rss_before, "rss_after": rss_after, "flood_s": flood_s, "acks": acks,
                    "sim_s": sim_s, "deviation_m": deviation_m[0]}

    seen = asyncio.run(session())
    print(seen)
    growth_mb = (seen["rss_after"] - seen["rss_before"]) / 2**20
    assert seen["acks"] >= 0.99 * COMMANDS, seen  # the vehicle answered (so handled) them all but a few
    assert growth_mb < 10.0, seen
    assert seen["deviation_m"] < 0.5 and seen["sim_s"] > 1.0, seen  # measured 0.2-0.25 m
    assert leftover_processes(tmp_path) == []


def test_gcs_signing_setup_keys_the_vehicle_and_gcs_commands_sign_with_the_key_file(tmp_path: Path) -> None:
    key_file, other_file, no_key_file = tmp_path / "key.hex", tmp_path / "other.hex", tmp_path / "zeros.hex"
    key_file.write_text(KEY.hex())
    other_file.write_text(OTHER_KEY.hex())
    no_key_file.write_text("0" * 64)
    gcs_log = tmp_path / "run" / "gcs.log"
    signed, signed_otherwise = ["--signing-key-file", str(key_file)], ["--signing-key-file", str(other_file)]

    async def session() -> None:
        async with Stack(tmp_path / "run", speed=0) as stack:
            # GIVEN a vehicle without a key WHEN `gcs signing setup --key-file F`
            assert await stack.run_gcs(["signing", "setup", "--key-file", str(key_file)]) == 0
            assert "signing key set" in gcs_log.read_text()
            # THEN gcs commands with --signing-key-file F work, and without it they are not heard
            assert await stack.run_gcs(["param", "set", "NAV_ACC_RAD", "2", *signed]) == 0
            assert await stack.run_gcs(["param", "set", "NAV_ACC_RAD", "3"]) == 1
            assert "does not sign with this key" not in gcs_log.read_text()
            assert await stack.run_gcs(["param", "get", "NAV_ACC_RAD", *signed_otherwise]) == 1
            assert "does not sign with this key" in gcs_log.read_text()
            # an unsigned setup with another key is refused, with the way out in the message
            assert await stack.run_gcs(["signing", "setup", "--key-file", str(other_file)]) == 1
            assert "it has a key already: sign the request with --signing-key-file" in gcs_log.read_text()
            # the all-zero key, signed with the key, removes signing: unsigned commands work again
            remove = ["signing", "setup", "--key-file", str(no_key_file), *signed]
            assert await stack.run_gcs(remove) == 0
            assert "signing removed" in gcs_log.read_text()
            assert await stack.run_gcs(["param", "get", "NAV_ACC_RAD"]) == 0
            assert "NAV_ACC_RAD = 2" in gcs_log.read_text()

    asyncio.run(session())
    assert leftover_processes(tmp_path) == []
