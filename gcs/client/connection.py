"""The link to one vehicle: identity, the GCS heartbeat, link-loss watch and message fan-out.

A :class:`Connection` wraps one :class:`flightkit.transport.MavlinkUdp`. Every packet received goes to
the listeners (logs), the newest message of each type from the vehicle is kept in :attr:`latest`, and
:meth:`subscribe` queues chosen types for one waiter, at most :data:`SUBSCRIPTION_QUEUE_MAX` of them:
a waiter that falls behind loses the oldest (counted in :attr:`Subscription.dropped`), never memory.
Protocol timeouts and the heartbeat run on the wall clock: they are about the link, not about flight.

With a signing key (:class:`flightkit.signing.Signing`) everything sent is signed and, as on the
vehicle, only HEARTBEAT and RADIO_STATUS are taken unsigned; a vehicle whose heartbeats come unsigned
(its key differs, or it has none) is named once in the log.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncIterator, Callable, Iterable

from flightkit.addresses import parse_link
from flightkit.signing import Signing
from flightkit.transport import MavlinkUdp, mavlink
from gcs.client.errors import GcsTimeoutError, LinkLostError, NoVehicleError

log = logging.getLogger("gcs.client")

Listener = Callable[[mavlink.MAVLink_message], None]

DEFAULT_URL = "udpin:0.0.0.0:14550"
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
HEARTBEAT_PERIOD_S = 1.0
SUBSCRIPTION_QUEUE_MAX = 1000
"""Messages one subscription holds (ten seconds of its fastest stream, and more than a transfer needs)."""
_WATCH_PERIOD_S = 0.2
_LINK_LOST = object()  # put into every subscription's queue when the vehicle's heartbeat stops


class Subscription:
    """Messages of the chosen types from the vehicle, queued in arrival order until :meth:`close`."""

    def __init__(
        self, connection: Connection, types: frozenset[str], max_queued: int = SUBSCRIPTION_QUEUE_MAX
    ) -> None:
        self.types = types
        self.dropped = 0  # the oldest messages dropped because the waiter fell behind
        self._connection = connection
        self._queue: asyncio.Queue[object] = asyncio.Queue(max_queued)

    def put(self, item: object) -> None:
        """Queue a message (or the link-lost marker); when full, the oldest goes. Called by the connection."""
        if self._queue.full():
            self._queue.get_nowait()
            self.dropped += 1
        self._queue.put_nowait(item)

    async def get(self, timeout_s: float | None = None) -> mavlink.MAVLink_message:
        """The next message; :class:`GcsTimeoutError` after ``timeout_s``, :class:`LinkLostError` on loss."""
        if self._connection.link_lost and self._queue.empty():
            raise LinkLostError(self._connection.link_lost_message())
        try:  # asyncio.timeout, not wait_for: on 3.11 wait_for can swallow an outer cancellation
            async with asyncio.timeout(timeout_s):
                item = await self._queue.get()
        except TimeoutError:
            raise GcsTimeoutError(f"no {'/'.join(sorted(self.types))} within {timeout_s:g} s") from None
        if item is _LINK_LOST:
            raise LinkLostError(self._connection.link_lost_message())
        return item  # type: ignore[return-value]

    async def within(self, timeout_s: float) -> AsyncIterator[mavlink.MAVLink_message]:
        """The messages that arrive within ``timeout_s`` from now; :class:`LinkLostError` on loss."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                msg = await self.get(remaining)
            except GcsTimeoutError:
                return
            yield msg

    def close(self) -> None:
        """Stop queueing."""
        self._connection.unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Connection:
    """One MAVLink link to one vehicle (the first non-GCS system whose HEARTBEAT is heard)."""

    def __init__(self, link_timeout_s: float, listeners: Iterable[Listener] = ()) -> None:
        self.link: MavlinkUdp  # bound by open()
        self.signing = Signing()
        self.link_timeout_s = link_timeout_s
        self.vehicle_sysid: int | None = None
        self.vehicle_compid: int = 1
        self.latest: dict[str, mavlink.MAVLink_message] = {}
        self.link_lost = False
        self._listeners: list[Listener] = list(listeners)
        self._subscriptions: set[Subscription] = set()
        self._last_heartbeat_s = 0.0
        self._vehicle_heard = asyncio.Event()
        self._told_unsigned = False
        self._tasks: list[asyncio.Task[None]] = []

    @classmethod
    async def open(
        cls,
        url: str = DEFAULT_URL,
        listeners: Iterable[Listener] = (),
        link_timeout_s: float = 5.0,
        signing_key: bytes | None = None,
    ) -> Connection:
        """Bind the link (``udpin:``/``udpout:`` string) and start the 1 Hz GCS heartbeat; with
        ``signing_key`` (32 bytes) the link signs.

        Raises :class:`flightkit.addresses.AddressError` for a malformed or unbindable address.
        """
        address = parse_link(url, default_mode="udpin")
        connection = cls(link_timeout_s, listeners)
        connection.signing.set_key(signing_key)
        connection.link = await MavlinkUdp.open(
            address, GCS_SYSTEM_ID, GCS_COMPONENT_ID, on_message=lambda msg, _link: connection._receive(msg),
            signing=connection.signing,
        )
        connection._tasks = [
            asyncio.create_task(connection._heartbeat_loop()),
            asyncio.create_task(connection._watch_loop()),
        ]
        return connection

    @property
    def url(self) -> str:
        """The link string this connection was opened with."""
        return str(self.link.address)

    @property
    def mav(self) -> mavlink.MAVLink:
        """pymavlink encoder: ``connection.mav.command_long_send(...)`` sends to the vehicle."""
        return self.link.mav

    @property
    def target(self) -> tuple[int, int]:
        """(system, component) of the vehicle, for ``target_system`` / ``target_component``."""
        return (self.vehicle_sysid or 1, self.vehicle_compid)

    def add_listener(self, listener: Listener) -> None:
        """Call ``listener(msg)`` for every packet received from now on, from any system."""
        self._listeners.append(listener)

    def subscribe(self, *types: str) -> Subscription:
        """Queue the vehicle's messages of ``types`` (MAVLink names) from now on."""
        subscription = Subscription(self, frozenset(types))
        self._subscriptions.add(subscription)
        return subscription

    def unsubscribe(self, subscription: Subscription) -> None:
        """Stop queueing for ``subscription``."""
        self._subscriptions.discard(subscription)

    async def wait_vehicle(self, timeout_s: float | None) -> mavlink.MAVLink_message:
        """The vehicle's first HEARTBEAT; :class:`NoVehicleError` after ``timeout_s`` (None: no limit)."""
        try:
            async with asyncio.timeout(timeout_s):
                await self._vehicle_heard.wait()
        except TimeoutError:
            raise NoVehicleError(f"no vehicle heard on {self.url} within {timeout_s:g} s") from None
        return self.latest["HEARTBEAT"]

    def link_lost_message(self) -> str:
        """The one-line explanation of a lost link."""
        return f"link lost: no heartbeat from system {self.vehicle_sysid} for {self.link_timeout_s:g} s"

    async def close(self) -> None:
        """Stop the heartbeat and the watch, and close the socket."""
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks = []
        self.link.close()

    def _receive(self, msg: mavlink.MAVLink_message) -> None:
        for listener in self._listeners:
            listener(msg)
        msg_type = msg.get_type()
        sysid = msg.get_srcSystem()
        if self.vehicle_sysid is None:
            if msg_type != "HEARTBEAT" or msg.type == mavlink.MAV_TYPE_GCS:
                return
            self.vehicle_sysid, self.vehicle_compid = sysid, msg.get_srcComponent()
            self._vehicle_heard.set()
            self._send_heartbeat()  # now (udpin) the vehicle's address is known: a short command counts too
        elif sysid != self.vehicle_sysid:
            return
        if msg_type == "HEARTBEAT":
            if msg.get_srcComponent() != self.vehicle_compid:
                return
            self._last_heartbeat_s = time.monotonic()
            self.link_lost = False
            if self.signing.keyed and not msg.get_signed() and not self._told_unsigned:
                self._told_unsigned = True
                log.warning("vehicle %d does not sign with this key (another key, or none: "
                            "gcs signing setup); only its heartbeats are taken", sysid)
        self.latest[msg_type] = msg
        for subscription in self._subscriptions:
            if msg_type in subscription.types:
                subscription.put(msg)

    def _send_heartbeat(self) -> None:
        gcs, no_autopilot = mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID
        self.mav.heartbeat_send(gcs, no_autopilot, 0, 0, mavlink.MAV_STATE_ACTIVE)

    async def _heartbeat_loop(self) -> None:
        while True:
            self._send_heartbeat()
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    async def _watch_loop(self) -> None:
        while True:
            await asyncio.sleep(_WATCH_PERIOD_S)
            silent_s = time.monotonic() - self._last_heartbeat_s
            if self.vehicle_sysid is not None and not self.link_lost and silent_s > self.link_timeout_s:
                self.link_lost = True
                for subscription in self._subscriptions:
                    subscription.put(_LINK_LOST)
