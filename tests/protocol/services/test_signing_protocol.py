"""MAVLink 2 signing on the services' links, against ground stations that are plain pymavlink codecs on
real sockets (shared/CONTRACT.md "Signing").

Packets the ground station must get wrong on purpose (unsigned, signed with another key, replayed,
from a forged stream) are packed by a bare pymavlink ``MAVLink`` object set up as pymavlink's own
documentation shows (``signing.secret_key``, ``link_id``, ``timestamp``, ``sign_outgoing``) and written
to the socket as they are.
"""

from __future__ import annotations

import asyncio
import json
import stat
from pathlib import Path

from flightkit.signing import Signing, wall_timestamp
from flightkit.transport import mavlink
from tests.packets import packed, signature_timestamp
from tests.protocol.services.harness import GCS_SYSID, GroundStation, Vehicle, connected, run

KEY = bytes(range(1, 33))
OTHER_KEY = bytes([7] * 32)
NO_KEY = bytes(32)
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def param_set(value: float) -> mavlink.MAVLink_param_set_message:
    return mavlink.MAVLink_param_set_message(1, 1, b"NAV_ACC_RAD", value, REAL32)


def arm_command(arm: bool = True) -> mavlink.MAVLink_command_long_message:
    return mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)


def setup_signing(key: bytes, timestamp: int = 0) -> mavlink.MAVLink_setup_signing_message:
    return mavlink.MAVLink_setup_signing_message(1, 1, list(key), timestamp)


async def param_echo(gcs: GroundStation, timeout_s: float = 0.3) -> mavlink.MAVLink_message | None:
    return await gcs.expect("PARAM_VALUE", timeout_s, lambda m: m.param_id == "NAV_ACC_RAD")


async def settle() -> None:
    await asyncio.sleep(0.1)  # let the datagrams arrive and be handled


def test_without_a_key_nothing_is_signed_and_nothing_is_checked() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            # GIVEN a vehicle without a key WHEN a station signs with a key the vehicle does not know
            gcs.drain()
            gcs.link.write(packed(param_set(2.0), OTHER_KEY))
            # THEN it is taken as today, and the vehicle's messages go out unsigned
            assert await param_echo(gcs) is not None and vehicle.params.get("NAV_ACC_RAD") == 2.0
            heartbeat = await gcs.expect("HEARTBEAT", 1.0)
            assert heartbeat is not None
            assert not heartbeat.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED
            assert vehicle.links.stats.signing_rejected == 0

    run(scenario)


def test_an_unsigned_setup_signing_keys_the_vehicle_and_then_only_signed_messages_count() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            # GIVEN a vehicle without a key, WHEN a station sends SETUP_SIGNING unsigned
            gcs.link.write(packed(setup_signing(KEY), None))
            await settle()
            # THEN it is keyed, says so, and what it sends is signed with the key
            assert vehicle.links.signing.keyed
            gcs.drain()
            signer = Signing(KEY)
            heartbeat = await gcs.expect("HEARTBEAT", 1.0)
            assert heartbeat is not None and signer.signature_matches(heartbeat.get_msgbuf())
            assert "signing: key set" in gcs.texts()

            # WHEN the station sends PARAM_SET and arm unsigned, or signed with another key
            gcs.drain()
            for key in (None, OTHER_KEY):
                gcs.link.write(packed(param_set(3.0), key))
                gcs.link.write(packed(arm_command(), key))
            await settle()
            # THEN none is executed or answered, and each is counted
            assert vehicle.params.get("NAV_ACC_RAD") == 0.5 and vehicle.arm.executions == 0
            assert await gcs.expect(("PARAM_VALUE", "COMMAND_ACK"), 0.2) is None
            assert vehicle.links.stats.signing_rejected == 4

            # WHEN they come signed with the key THEN they are executed
            gcs.link.write(packed(param_set(3.0), KEY))
            assert await param_echo(gcs) is not None and vehicle.params.get("NAV_ACC_RAD") == 3.0
            gcs.link.write(packed(arm_command(), KEY))
            assert (await gcs.expect("COMMAND_ACK", 0.5)).result == mavlink.MAV_RESULT_ACCEPTED
            assert vehicle.arm.armed

    run(scenario)


def test_a_replayed_message_is_refused() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            vehicle.links.signing.set_key(KEY)
            # GIVEN a signed disarm that was executed, and a later signed arm
            disarm = packed(arm_command(arm=False), KEY)
            gcs.link.write(disarm)
            await settle()
            gcs.link.write(packed(arm_command(), KEY))
            await settle()
            assert vehicle.arm.armed and vehicle.arm.executions == 2
            # WHEN someone who recorded the disarm sends it again
            gcs.drain()
            gcs.link.write(disarm)
            await settle()
            # THEN it is refused: the vehicle stays armed, nothing answers, the refusal is counted
            assert vehicle.arm.armed and vehicle.arm.executions == 2
            assert await gcs.expect("COMMAND_ACK", 0.2) is None
            assert vehicle.links.stats.signing_rejected == 1

    run(scenario)


def test_a_message_heard_on_one_link_cannot_be_replayed_on_another() -> None:
    async def scenario() -> None:
        first, second = await GroundStation.open(), await GroundStation.open()
        vehicle = await Vehicle.start([first.port, second.port])
        try:
            await first.wait_connected()
            await second.wait_connected()
            vehicle.links.signing.set_key(KEY)
            recorded = packed(param_set(4.0), KEY)
            first.link.write(recorded)
            assert await param_echo(first) is not None
            vehicle.params.set("NAV_ACC_RAD", 0.5)
            second.link.write(recorded)  # the same bytes, on the other link
            await settle()
            assert vehicle.params.get("NAV_ACC_RAD") == 0.5
            assert vehicle.links.stats.signing_rejected == 1
        finally:
            await vehicle.stop()
            first.close()
            second.close()

    run(scenario)


def test_a_forged_packet_with_a_future_timestamp_does_not_lock_out_the_genuine_station() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            vehicle.links.signing.set_key(KEY)
            gcs.link.write(packed(param_set(1.0), KEY))
            assert await param_echo(gcs) is not None
            # GIVEN an attacker who forges the station's stream (same link id, system, component)
            # with a timestamp an hour ahead, and a signature it cannot make
            future = wall_timestamp() + 3600 * 100_000
            gcs.link.write(packed(param_set(9.0), OTHER_KEY, timestamp=future))
            await settle()
            # THEN the station's next genuine message still counts (pymavlink alone would call it a replay)
            gcs.link.write(packed(param_set(2.0), KEY))
            assert await param_echo(gcs) is not None and vehicle.params.get("NAV_ACC_RAD") == 2.0
            assert vehicle.links.stats.signing_rejected == 1

    run(scenario)


def test_once_keyed_only_a_signed_setup_signing_changes_the_key_and_a_signed_zero_key_removes_it() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            vehicle.links.signing.set_key(KEY)
            gcs.link.write(packed(setup_signing(OTHER_KEY), None))  # unsigned: ignored
            gcs.link.write(packed(setup_signing(NO_KEY), OTHER_KEY))  # signed with another key: ignored
            await settle()
            assert vehicle.links.signing.key == KEY
            gcs.link.write(packed(setup_signing(OTHER_KEY), KEY))  # signed with the key: changes it
            await settle()
            assert vehicle.links.signing.key == OTHER_KEY
            gcs.link.write(packed(setup_signing(NO_KEY), OTHER_KEY))
            await settle()
            assert not vehicle.links.signing.keyed
            gcs.drain()
            gcs.link.write(packed(param_set(2.0), None))  # unsigned is fine again
            assert await param_echo(gcs) is not None

    run(scenario)


def test_the_key_is_not_changed_while_armed() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            vehicle.arm.armed = True
            since = len(gcs.log)
            gcs.link.write(packed(setup_signing(KEY), None))
            await settle()
            assert not vehicle.links.signing.keyed
            assert "signing: key not changed while armed" in gcs.texts(since)

    run(scenario)


def test_a_keyed_station_gets_signed_telemetry_and_only_signed_heartbeats_hold_off_the_failsafe() -> None:
    async def scenario() -> None:
        gcs = await GroundStation.open(signing_key=KEY)
        vehicle = await Vehicle.start([gcs.port])
        vehicle.links.signing.set_key(KEY)
        try:
            await gcs.wait_connected()
            vehicle.run_streams(1.0)
            attitude = await gcs.expect("ATTITUDE", 1.0)
            assert attitude is not None and attitude.get_signed()
            link = vehicle.links.links[0]
            heartbeat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4, 3)
            gcs.link.write(packed(heartbeat, None))  # anyone can send this one
            await settle()
            assert vehicle.links.gcs_heartbeat_s(link) is None
            gcs.link.write(packed(heartbeat, KEY))
            await settle()
            assert vehicle.links.gcs_heartbeat_age_s() < 1.0
        finally:
            await vehicle.stop()
            gcs.close()

    run(scenario)


def test_the_key_and_its_timestamp_survive_a_restart_in_a_file_only_the_owner_reads(tmp_path: Path) -> None:
    async def scenario() -> None:
        async with connected(tmp_path) as (vehicle, gcs):
            assert not (tmp_path / "signing.json").exists()  # no key: no file
            gcs.link.write(packed(setup_signing(KEY), None))
            await settle()
            assert vehicle.links.signing.keyed
        path = tmp_path / "signing.json"
        stored = json.loads(path.read_text())
        assert stored["secret_key"] == KEY.hex() and stored["timestamp"] >= wall_timestamp() - 100_000
        assert stat.S_IMODE(path.stat().st_mode) == 0o600

        # GIVEN a stored timestamp an hour ahead of the clock WHEN the vehicle starts again
        ahead = wall_timestamp() + 3600 * 100_000
        path.write_text(json.dumps({"secret_key": KEY.hex(), "timestamp": ahead}))
        gcs = await GroundStation.open(signing_key=KEY)
        vehicle = await Vehicle.start([gcs.port], tmp_path)
        try:
            # THEN it is keyed and signs from the stored timestamp on: max(stored, now)
            heartbeat = await gcs.expect("HEARTBEAT", 1.0)
            assert heartbeat is not None and heartbeat.get_signed()
            assert signature_timestamp(heartbeat) >= ahead
        finally:
            await vehicle.stop()
            gcs.close()
        assert json.loads(path.read_text())["timestamp"] > ahead  # saved again at exit

    run(scenario)


def test_with_sysid_enforced_only_the_named_ground_station_commands_and_feeds_the_failsafe() -> None:
    async def scenario() -> None:
        async with connected() as (vehicle, gcs):
            link = vehicle.links.links[0]
            vehicle.links.gcs_sysid = GCS_SYSID  # SYSID_ENFORCE = 1, SYSID_MYGCS = 255
            stranger = 200
            heartbeat = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4, 3)
            gcs.drain()
            gcs.link.write(packed(heartbeat, None, sysid=stranger))
            gcs.link.write(packed(arm_command(), None, sysid=stranger))
            await settle()
            assert vehicle.links.gcs_heartbeat_s(link) is None and vehicle.arm.executions == 0
            assert await gcs.expect("COMMAND_ACK", 0.2) is None
            assert vehicle.links.foreign_dropped == 2
            gcs.link.write(packed(heartbeat, None))
            gcs.link.write(packed(arm_command(), None))
            assert (await gcs.expect("COMMAND_ACK", 0.5)).result == mavlink.MAV_RESULT_ACCEPTED
            assert vehicle.links.gcs_heartbeat_s(link) is not None

    run(scenario)
