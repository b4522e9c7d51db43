"""Test rig for the MAVLink services: the real services on real sockets, a ground station speaking the
spec's client side with pymavlink, and a seeded lossy UDP proxy between them.

- :class:`Vehicle`: a LinkSet with every service of ``autopilot.services`` (real ParamStore,
  MissionStore, a CommandServer with small real handlers, a StreamScheduler; :class:`FlightStandIn`
  in the place of the flight logic), announcing itself with a HEARTBEAT every few wall milliseconds
  so udpin peers learn its address.
- :class:`GroundStation`: a ``udpin`` MavlinkUdp (sysid 255, comp 190) with the client halves of the
  mission, parameter and command protocols, each with the spec's timeout/retry loop.
- :class:`LossyProxy`: forwards datagrams both ways and drops a seeded fraction in each direction.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.navigation import modes
from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.events import ACCEPTED, CommandOutcome
from autopilot.navigation.modes import FlightMode
from autopilot.paramspec import ParamSpec, param, specs_of
from autopilot.services.commands import CommandRequest, CommandResult, CommandServer
from autopilot.services.failsafe_config import FailsafeConfig
from autopilot.services.identity import autopilot_version_message
from autopilot.services.links import LinkSet
from autopilot.services.mission_items import MissionType
from autopilot.services.mission_protocol import MissionServer
from autopilot.services.mission_store import Items, MissionStore
from autopilot.services.params import ParamServer, ParamStore, decode_value
from autopilot.services.signing import SigningService
from autopilot.services.statustext import StatusText
from autopilot.services.streams import StreamScheduler
from flightkit.addresses import LinkAddress
from flightkit.signing import Signing
from flightkit.transport import MavlinkUdp, mavlink

GCS_SYSID, GCS_COMPID = 255, 190
# thirty more parameters, so that a list transfer is long enough to lose some of it
TuningConfig = dataclasses.make_dataclass(
    "TuningConfig",
    [(f"gain_{i:02d}", float, param(f"TST_GAIN_{i:02d}", 1.0, 0.0, 10.0, "", "gain")) for i in range(30)],
)


def value_of(msg: mavlink.MAVLink_param_value_message) -> float:
    """The value a PARAM_VALUE carries, decoded with its spec (INT32 travels bytewise)."""
    spec = next(s for s in vehicle_specs() if s.name == msg.param_id)
    return decode_value(spec, msg.param_value)


def vehicle_specs() -> list[ParamSpec]:
    """The parameters of the test vehicle: the contract's, the failsafe's and thirty test gains."""
    return specs_of(NavigationConfig) + specs_of(FailsafeConfig) + specs_of(TuningConfig)


@dataclass
class ArmHandler:
    """MAV_CMD_COMPONENT_ARM_DISARM: arms unless ``allowed`` is False; counts executions."""

    allowed: bool = True
    armed: bool = False
    executions: int = 0

    def __call__(self, request: CommandRequest) -> CommandResult:
        self.executions += 1
        if request.params[0] == 1 and not self.allowed:
            return CommandResult.temporarily_rejected("pre-arm checks failed")
        self.armed = request.params[0] == 1
        return CommandResult.accepted()


@dataclass
class RepositionHandler:
    """MAV_CMD_DO_REPOSITION: remembers the target latitude/longitude (deg) and altitude."""

    targets: list[tuple[float, float, float]] = field(default_factory=list)

    def __call__(self, request: CommandRequest) -> CommandResult:
        if math.isnan(request.lat_deg) or math.isnan(request.lon_deg):
            return CommandResult.denied("no position")
        self.targets.append((request.lat_deg, request.lon_deg, request.params[6]))
        return CommandResult.accepted()


@dataclass
class FlightStandIn:
    """The flight logic's side of the mission (a :class:`MissionFlight`) for a rig that flies nothing:
    it owns the current item (item 0 again on every new mission) and reports what a test sets."""

    store: MissionStore
    mission_current_seq: int = 0
    mission_state: int = mavlink.MISSION_STATE_NOT_STARTED
    mode: FlightMode = modes.LOITER

    def __post_init__(self) -> None:
        self.store.add_listener(MissionType.MISSION, self._on_new_mission)

    def _on_new_mission(self, items: Items) -> None:
        self.mission_current_seq = 0
        self.mission_state = mavlink.MISSION_STATE_NOT_STARTED

    def set_mission_current(self, seq: int) -> CommandOutcome:
        count = len(self.store.items(MissionType.MISSION))
        if not 0 <= seq < count:
            return CommandOutcome(False, "DENIED", f"No mission item {seq} ({count} items)")
        self.mission_current_seq = seq
        return ACCEPTED


def broken_handler(request: CommandRequest) -> CommandResult:
    """A handler with a bug (MAV_CMD_USER_1)."""
    raise RuntimeError("handler bug")


class Vehicle:
    """The services wired together as the autopilot will, minus flight logic and HIL."""

    def __init__(
        self, links: LinkSet, state_dir: Path | None, retry_timeout_s: float, max_retries: int
    ) -> None:
        self.links = links
        self.statustext = StatusText(links)
        self.params = ParamStore(vehicle_specs(), state_dir)
        self.param_server = ParamServer(links, self.params, self.statustext, send_interval_s=0.001)
        self.missions = MissionStore(state_dir)
        self.flight = FlightStandIn(self.missions)
        self.mission_server = MissionServer(
            links, self.missions, self.flight, self.statustext,
            retry_timeout_s=retry_timeout_s, max_retries=max_retries,
        )
        self.commands = CommandServer(links, self.statustext)
        self.arm = ArmHandler()
        self.reposition = RepositionHandler()
        self.commands.register(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, self.arm)
        self.commands.register(mavlink.MAV_CMD_DO_REPOSITION, self.reposition)
        self.commands.register(mavlink.MAV_CMD_USER_1, broken_handler)
        self.streams = StreamScheduler(links)
        self.streams.add(mavlink.MAVLINK_MSG_ID_ATTITUDE, self._attitude, 20.0)
        self.streams.add(
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, self.mission_server.mission_current_message, 1.0
        )
        self.streams.add(mavlink.MAVLINK_MSG_ID_HOME_POSITION, lambda: None, 0.5)  # no home yet
        self.streams.add(
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            lambda: autopilot_version_message(self.param_server.encoding),
        )
        self.streams.register_commands(self.commands)
        self.signing = SigningService(links, self.statustext, state_dir, None, armed=lambda: self.arm.armed)
        self.sim_time_us = 0
        self._heartbeat_task: asyncio.Task[None] | None = None

    @classmethod
    async def start(
        cls,
        ports: Sequence[int],
        state_dir: Path | None = None,
        retry_timeout_s: float = 0.05,
        max_retries: int = 5,
        heartbeat_interval_s: float = 0.02,
    ) -> Vehicle:
        """Open one udpout link per port on 127.0.0.1 and start announcing."""
        links = await LinkSet.open([LinkAddress("udpout", "127.0.0.1", p) for p in ports])
        vehicle = cls(links, state_dir, retry_timeout_s, max_retries)
        vehicle._heartbeat_task = asyncio.get_running_loop().create_task(
            vehicle._announce(heartbeat_interval_s)
        )
        return vehicle

    def _attitude(self) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_attitude_message(self.sim_time_us // 1000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    async def _announce(self, interval_s: float) -> None:
        heartbeat = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_GENERIC,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            0,
            mavlink.MAV_STATE_STANDBY,
            3,
        )
        while True:
            self.links.send(heartbeat)
            await asyncio.sleep(interval_s)

    def run_streams(self, duration_s: float, step_us: int = 4000) -> None:
        """Advance simulated time by ``duration_s`` in 250 Hz ticks of the stream scheduler."""
        end_us = self.sim_time_us + round(duration_s * 1e6)
        while self.sim_time_us < end_us:
            self.sim_time_us += step_us
            self.streams.tick(self.sim_time_us)

    async def stop(self) -> None:
        """Stop announcing, drop transfers in progress, close the sockets."""
        if self._heartbeat_task is not None:
            self._heartbeat_task.cancel()
            await asyncio.gather(self._heartbeat_task, return_exceptions=True)
        self.param_server.close()
        self.mission_server.close()
        self.links.close()
        self.params.flush()
        self.signing.close()


def waypoint(seq: int, lat_deg: float, lon_deg: float, alt_m: float, **fields: float) -> dict:
    """Fields of a NAV_WAYPOINT MISSION_ITEM_INT in GLOBAL_RELATIVE_ALT_INT (overridable by ``fields``)."""
    item = dict(
        seq=seq,
        frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        command=mavlink.MAV_CMD_NAV_WAYPOINT,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=math.nan,
        x=round(lat_deg * 1e7),
        y=round(lon_deg * 1e7),
        z=alt_m,
    )
    item.update(fields)
    return item


def square_mission(n: int = 4) -> list[dict]:
    """Takeoff, ``n`` waypoints, a speed change, return to launch: n + 3 items."""
    items = [dict(waypoint(0, 47.397742, 8.545594, 5.0), command=mavlink.MAV_CMD_NAV_TAKEOFF, param4=0.0)]
    items.append(
        dict(
            waypoint(1, 0.0, 0.0, 0.0),
            command=mavlink.MAV_CMD_DO_CHANGE_SPEED,
            frame=mavlink.MAV_FRAME_MISSION,
            param1=1.0,
            param2=2.0,
            param3=-1.0,
            param4=0.0,
            x=0,
            y=0,
        )
    )
    for k in range(n):
        items.append(waypoint(2 + k, 47.397742 + 1e-4 * (k % 2), 8.545594 + 1e-4 * (k // 2), 5.0, param2=0.5))
    items.append(
        dict(
            waypoint(2 + n, 0.0, 0.0, 0.0),
            command=mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            frame=mavlink.MAV_FRAME_MISSION,
            param4=0.0,
            x=0,
            y=0,
        )
    )
    return items


def fence_item(
    seq: int, command: int, param1: float, lat_deg: float, lon_deg: float, **fields: float
) -> dict:
    """Fields of a fence MISSION_ITEM_INT (param1 = vertex count or radius m) in GLOBAL_INT."""
    item = waypoint(seq, lat_deg, lon_deg, 0.0, command=command, frame=mavlink.MAV_FRAME_GLOBAL_INT)
    item.update(param1=param1, param4=0.0, **fields)
    return item


def square_fence() -> list[dict]:
    """A 4-vertex inclusion polygon around the square, an exclusion circle inside it, a return point."""
    corners = [(47.397, 8.545), (47.3985, 8.545), (47.3985, 8.5465), (47.397, 8.5465)]
    polygon = [
        fence_item(k, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0, lat, lon)
        for k, (lat, lon) in enumerate(corners)
    ]
    circle = fence_item(4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 8.0, 47.39775, 8.54575)
    ret = fence_item(5, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, 0.0, 47.397742, 8.545594, z=10.0)
    return [*polygon, circle, ret]


def rally_points() -> list[dict]:
    """Two NAV_RALLY_POINTs 10 m above home."""
    return [
        waypoint(k, 47.3978 + 1e-4 * k, 8.5456, 10.0, command=mavlink.MAV_CMD_NAV_RALLY_POINT, param4=0.0)
        for k in range(2)
    ]


class GroundStation:
    """The client side of the protocols, on a ``udpin`` socket; every received message is kept in ``log``."""

    def __init__(self, link: MavlinkUdp) -> None:
        self.link = link
        self.mav = link.mav
        self.log: list[mavlink.MAVLink_message] = []
        self._inbox: asyncio.Queue[mavlink.MAVLink_message] = asyncio.Queue()
        self._pump = asyncio.get_running_loop().create_task(self._run_pump())

    @classmethod
    async def open(cls, port: int = 0, signing_key: bytes | None = None) -> GroundStation:
        """Bind 127.0.0.1:``port`` (0: any free port); with ``signing_key`` it signs and checks."""
        link = await MavlinkUdp.open(
            LinkAddress("udpin", "127.0.0.1", port), GCS_SYSID, GCS_COMPID, signing=Signing(signing_key)
        )
        return cls(link)

    @property
    def port(self) -> int:
        """The bound UDP port (where the vehicle's udpout link must send)."""
        return self.link.local_port

    async def _run_pump(self) -> None:
        while True:
            msg = await self.link.recv()
            self.log.append(msg)
            self._inbox.put_nowait(msg)

    def close(self) -> None:
        """Stop receiving and close the socket."""
        self._pump.cancel()
        self.link.close()

    def texts(self, since: int = 0) -> list[str]:
        """The STATUSTEXTs that arrived since log index ``since``."""
        return [m.text for m in self.log[since:] if m.get_type() == "STATUSTEXT"]

    def count(self, msg_type: str, since: int = 0) -> int:
        """How many ``msg_type`` messages arrived since log index ``since``."""
        return sum(1 for m in self.log[since:] if m.get_type() == msg_type)

    def drain(self) -> None:
        """Forget what is waiting in the inbox (the log keeps it)."""
        while not self._inbox.empty():
            self._inbox.get_nowait()

    async def expect(
        self,
        types: str | Iterable[str],
        timeout_s: float = 1.0,
        where: Callable[[mavlink.MAVLink_message], bool] | None = None,
    ) -> mavlink.MAVLink_message | None:
        """The next message of one of ``types`` (matching ``where``) within ``timeout_s``; None if none."""
        wanted = {types} if isinstance(types, str) else set(types)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                async with asyncio.timeout(left):
                    msg = await self._inbox.get()
            except TimeoutError:
                return None
            if msg.get_type() in wanted and (where is None or where(msg)):
                return msg
        return None

    async def wait_connected(self, timeout_s: float = 2.0) -> None:
        """Wait for the vehicle's HEARTBEAT (after it, replies reach the vehicle)."""
        assert await self.expect("HEARTBEAT", timeout_s, lambda m: m.get_srcSystem() == 1), (
            "no vehicle heartbeat"
        )

    # -- missions: the spec's client side --------------------------------------------------------------

    def _send_item(self, item: dict, mission_type: int, legacy: bool) -> None:
        if legacy:
            fields = dict(item, x=item["x"] * 1e-7, y=item["y"] * 1e-7)
            self.mav.mission_item_send(1, 1, **fields, mission_type=mission_type)
        else:
            self.mav.mission_item_int_send(1, 1, **item, mission_type=mission_type)

    async def upload(
        self,
        items: Sequence[dict],
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        legacy: bool = False,
        timeout_s: float = 0.3,
        item_timeout_s: float = 0.1,
        retries: int = 5,
    ) -> int | None:
        """Upload ``items`` (MISSION_ITEM_INT fields); the MISSION_ACK result, None on timeout.

        MISSION_COUNT is resent until the first request comes; after that the item last sent is
        resent when no new request or the ACK follows within ``item_timeout_s``.
        """
        self.drain()
        self.mav.mission_count_send(1, 1, len(items), mission_type)
        last: dict | None = None
        tries = 0
        while True:
            msg = await self.expect(
                ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                timeout_s if last is None else item_timeout_s,
                lambda m: m.mission_type == mission_type and m.target_system == GCS_SYSID,
            )
            if msg is None:
                tries += 1
                if tries > retries:
                    return None
                if last is None:
                    self.mav.mission_count_send(1, 1, len(items), mission_type)
                else:
                    self._send_item(last, mission_type, legacy)
                continue
            tries = 0
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            last = items[msg.seq]
            self._send_item(last, mission_type, legacy)

    async def download(
        self,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        legacy_request: bool = False,
        timeout_s: float = 0.3,
        item_timeout_s: float = 0.1,
        retries: int = 5,
    ) -> list[mavlink.MAVLink_message] | int | None:
        """Download a mission: its MISSION_ITEM_INTs, a MISSION_ACK error code, or None on timeout."""
        self.drain()
        reply = await self._request(
            lambda: self.mav.mission_request_list_send(1, 1, mission_type),
            ("MISSION_COUNT", "MISSION_ACK"),
            timeout_s,
            retries,
            lambda m: m.mission_type == mission_type,
        )
        if reply is None or reply.get_type() == "MISSION_ACK":
            return None if reply is None else reply.type
        items = []
        for seq in range(reply.count):
            send = self.mav.mission_request_send if legacy_request else self.mav.mission_request_int_send
            item = await self._request(
                lambda seq=seq, send=send: send(1, 1, seq, mission_type),
                "MISSION_ITEM_INT",
                item_timeout_s,
                retries,
                lambda m, seq=seq: m.seq == seq,
            )
            if item is None:
                return None
            items.append(item)
        self.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return items

    async def clear(self, mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> int | None:
        """MISSION_CLEAR_ALL; the MISSION_ACK result or None."""
        self.drain()
        ack = await self._request(
            lambda: self.mav.mission_clear_all_send(1, 1, mission_type),
            "MISSION_ACK",
            0.3,
            5,
            lambda m: m.mission_type == mission_type,
        )
        return None if ack is None else ack.type

    async def _request(
        self,
        send: Callable[[], None],
        types: str | Iterable[str],
        timeout_s: float,
        retries: int,
        where: Callable[[mavlink.MAVLink_message], bool] | None = None,
    ) -> mavlink.MAVLink_message | None:
        """Send, wait ``timeout_s`` for the answer, resend up to ``retries`` times."""
        for _ in range(retries + 1):
            send()
            reply = await self.expect(types, timeout_s, where)
            if reply is not None:
                return reply
        return None

    # -- parameters ---------------------------------------------------------------------------------------

    async def param_set(
        self,
        name: str,
        value: float,
        param_type: int = mavlink.MAV_PARAM_TYPE_REAL32,
        timeout_s: float = 0.1,
        retries: int = 5,
    ) -> mavlink.MAVLink_message | None:
        """PARAM_SET until a PARAM_VALUE of ``name`` comes back; that PARAM_VALUE or None."""
        self.drain()
        return await self._request(
            lambda: self.mav.param_set_send(1, 1, name.encode(), value, param_type),
            "PARAM_VALUE",
            timeout_s,
            retries,
            lambda m: m.param_id == name,
        )

    async def param_read(
        self, name: str = "", index: int = -1, timeout_s: float = 0.1
    ) -> mavlink.MAVLink_message | None:
        """PARAM_REQUEST_READ by name (index -1) or by index; the PARAM_VALUE or None."""
        self.drain()
        return await self._request(
            lambda: self.mav.param_request_read_send(1, 1, name.encode(), index),
            "PARAM_VALUE",
            timeout_s,
            5,
            lambda m: m.param_id == name if index < 0 else m.param_index == index,
        )

    async def param_list(
        self, idle_timeout_s: float = 0.1, rounds: int = 10
    ) -> dict[str, mavlink.MAVLink_message]:
        """PARAM_REQUEST_LIST, then re-request missing indices one by one (as QGroundControl does)."""
        self.drain()
        self.mav.param_request_list_send(1, 1)
        received: dict[int, mavlink.MAVLink_message] = {}
        count = None
        for _ in range(rounds):
            while (msg := await self.expect("PARAM_VALUE", idle_timeout_s)) is not None:
                received[msg.param_index] = msg
                count = msg.param_count
            if count is None:
                self.mav.param_request_list_send(1, 1)
                continue
            missing = [i for i in range(count) if i not in received]
            if not missing:
                break
            for index in missing:
                self.mav.param_request_read_send(1, 1, b"", index)
        return {m.param_id: m for m in received.values()}

    # -- commands -----------------------------------------------------------------------------------------

    async def command_long(
        self,
        command: int,
        *params: float,
        confirmation: int = 0,
        target_system: int = 1,
        timeout_s: float = 0.5,
    ) -> mavlink.MAVLink_message | None:
        """One COMMAND_LONG (params padded to seven); the COMMAND_ACK for it or None."""
        self.drain()
        padded = (list(params) + [0.0] * 7)[:7]
        self.mav.command_long_send(target_system, 1, command, confirmation, *padded)
        return await self.expect("COMMAND_ACK", timeout_s, lambda m: m.command == command)


def run(scenario: Callable[[], Awaitable[None]], timeout_s: float = 10.0) -> None:
    """Run an async test body on a fresh event loop, failing it after ``timeout_s``."""

    async def bounded() -> None:
        async with asyncio.timeout(timeout_s):
            await scenario()

    asyncio.run(bounded())


def unwritable_state_dir(tmp_path: Path) -> Path:
    """A state folder that cannot be made: a file stands where it should be."""
    blocked = tmp_path / "state"
    blocked.write_text("a file where the state folder should be")
    return blocked


@asynccontextmanager
async def connected(
    state_dir: Path | None = None, **vehicle_options: float
) -> AsyncIterator[tuple[Vehicle, GroundStation]]:
    """A vehicle with one link to one ground station, both up and aware of each other."""
    gcs = await GroundStation.open()
    vehicle = await Vehicle.start([gcs.port], state_dir, **vehicle_options)
    try:
        await gcs.wait_connected()
        yield vehicle, gcs
    finally:
        await vehicle.stop()
        gcs.close()


class LossyProxy:
    """UDP between a vehicle (udpout to :attr:`vehicle_port`) and a ground station on ``client_port``.

    Each direction drops a fraction ``drop_rate`` of datagrams, decided by its own seeded generator.
    """

    def __init__(self, client_port: int, drop_rate: float, seed: int) -> None:
        self.client_port = client_port
        self.drop_rate = drop_rate
        self.dropped = {"up": 0, "down": 0}  # up: ground station -> vehicle
        self.forwarded = {"up": 0, "down": 0}
        self._rng = {"up": np.random.default_rng(seed), "down": np.random.default_rng(seed + 1)}
        self._vehicle_side: asyncio.DatagramTransport | None = None
        self._client_side: asyncio.DatagramTransport | None = None
        self._vehicle_addr: tuple[str, int] | None = None

    @classmethod
    async def open(cls, client_port: int, drop_rate: float, seed: int) -> LossyProxy:
        """Bind both sides on 127.0.0.1."""
        proxy = cls(client_port, drop_rate, seed)
        loop = asyncio.get_running_loop()
        proxy._vehicle_side, _ = await loop.create_datagram_endpoint(
            lambda: _Side(proxy._from_vehicle), local_addr=("127.0.0.1", 0)
        )
        proxy._client_side, _ = await loop.create_datagram_endpoint(
            lambda: _Side(proxy._from_client), local_addr=("127.0.0.1", 0)
        )
        return proxy

    @property
    def vehicle_port(self) -> int:
        """Where the vehicle's udpout link sends."""
        assert self._vehicle_side is not None
        return self._vehicle_side.get_extra_info("sockname")[1]

    def _keep(self, direction: str) -> bool:
        if self._rng[direction].random() < self.drop_rate:
            self.dropped[direction] += 1
            return False
        self.forwarded[direction] += 1
        return True

    def _from_vehicle(self, data: bytes, addr: tuple[str, int]) -> None:
        self._vehicle_addr = addr
        if self._keep("down"):
            assert self._client_side is not None
            self._client_side.sendto(data, ("127.0.0.1", self.client_port))

    def _from_client(self, data: bytes, addr: tuple[str, int]) -> None:
        if self._vehicle_addr is not None and self._keep("up"):
            assert self._vehicle_side is not None
            self._vehicle_side.sendto(data, self._vehicle_addr)

    def close(self) -> None:
        """Close both sockets."""
        for side in (self._vehicle_side, self._client_side):
            if side is not None:
                side.close()


class _Side(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes, tuple[str, int]], None]) -> None:
        self.on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        self.on_datagram(data, addr)
