"""The autopilot's ground-station and API links: several :class:`~flightkit.transport.MavlinkUdp` as one.

A :class:`LinkSet` broadcasts telemetry to every link, replies on the link a request came from, hands
each incoming message to the handlers registered for its type and keeps what the commander and
SYS_STATUS need: the wall time of the last ground-station HEARTBEAT on each link (GCS-lost failsafe)
and the malformed-datagram counters summed over links (``errors_comm`` / ``drop_rate_comm``).

The links sign with one :class:`~flightkit.signing.Signing` (:attr:`LinkSet.signing`; link ids 0, 1, …
in the order the links were given), so they share the key, the timestamp and the replay table. While
keyed, only a *signed* ground-station HEARTBEAT holds off the link-loss failsafe: an unsigned one is
taken (the contract lets HEARTBEAT through), but anyone can send that.

With :attr:`LinkSet.gcs_sysid` set (ArduPilot's SYSID_ENFORCE with SYSID_MYGCS), messages from any
other system are dropped before dispatch (our own system's are kept, RADIO_STATUS from anyone), so
only that ground station commands the vehicle and feeds the failsafe; counted in
:attr:`LinkSet.foreign_dropped`.

Messages addressed to another system (``target_system`` neither ours nor 0) are dropped before
dispatch. ``target_component`` is not checked: this system has one component, and ground stations
address mission messages to 0, 1 or 190 alike. A handler that raises is logged and counted, never
propagated: bad input must not stop the receive loop.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator

from flightkit.addresses import LinkAddress
from flightkit.signing import Signing
from flightkit.transport import LinkStats, MavlinkUdp, mavlink

logger = logging.getLogger(__name__)

Handler = Callable[[mavlink.MAVLink_message, MavlinkUdp], None]

_MESSAGE_TYPES = frozenset(cls.msgname for cls in mavlink.mavlink_map.values())


class LinkSet:
    """The ground-station/API links of one MAVLink system (``system_id``, ``component_id``).

    ``wall_clock`` (seconds, monotonic) stamps ground-station heartbeats; it is injectable for tests.
    """

    def __init__(
        self, system_id: int = 1, component_id: int = 1, wall_clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self.links: list[MavlinkUdp] = []
        self.handler_errors = 0  # handler exceptions caught, summed over message types
        self.signing = Signing()
        self.gcs_sysid: int | None = None
        """The only ground station heard (SYSID_ENFORCE on, SYSID_MYGCS); None: every system is heard."""
        self.foreign_dropped = 0  # messages from other systems while gcs_sysid is set
        self._wall_clock = wall_clock
        self._handlers: dict[str, list[Handler]] = defaultdict(list)
        self._gcs_heartbeat_s: dict[MavlinkUdp, float] = {}

    @classmethod
    async def open(
        cls,
        addresses: Iterable[LinkAddress],
        system_id: int = 1,
        component_id: int = 1,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> LinkSet:
        """Open one :class:`MavlinkUdp` per address (usually ``udpout``); AddressError if one cannot bind."""
        links = cls(system_id, component_id, wall_clock)
        try:
            for link_id, address in enumerate(addresses):
                link = await MavlinkUdp.open(
                    address, system_id, component_id, links._dispatch, signing=links.signing, link_id=link_id
                )
                links.links.append(link)
        except BaseException:
            links.close()
            raise
        return links

    def close(self) -> None:
        """Close every socket."""
        for link in self.links:
            link.close()

    # -- sending ---------------------------------------------------------------------------------------

    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Broadcast ``msg`` on every link."""
        for link in self.links:
            link.send(msg)

    def reply(self, link: MavlinkUdp, msg: mavlink.MAVLink_message) -> None:
        """Send ``msg`` on ``link`` only (the link a request came from)."""
        link.send(msg)

    @contextlib.contextmanager
    def batch(self) -> Iterator[None]:
        """Send what the block sends together: as few datagrams per link as fit (``MavlinkUdp.batch``)."""
        with contextlib.ExitStack() as stack:
            for link in self.links:
                stack.enter_context(link.batch())
            yield

    # -- receiving -------------------------------------------------------------------------------------

    def subscribe(self, msg_type: str, handler: Handler) -> None:
        """Call ``handler(msg, link)`` for every received message of type ``msg_type`` (e.g. "PARAM_SET")."""
        if msg_type not in _MESSAGE_TYPES:
            raise ValueError(f"unknown MAVLink message type {msg_type!r}")
        self._handlers[msg_type].append(handler)

    def _dispatch(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system_id):
            return
        msg_type = msg.get_type()
        if self.gcs_sysid is not None and msg.get_srcSystem() not in (self.gcs_sysid, self.system_id):
            if msg_type != "RADIO_STATUS":
                self.foreign_dropped += 1
                return
        if msg_type == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
            if msg.get_signed() or not self.signing.keyed:
                self._gcs_heartbeat_s[link] = self._wall_clock()
        for handler in self._handlers.get(msg_type, ()):
            try:
                handler(msg, link)
            except Exception:
                self.handler_errors += 1
                if self.handler_errors & (self.handler_errors - 1) == 0:  # 1, 2, 4, 8, ...: no log flood
                    logger.exception("handler for %s failed (%d failures)", msg_type, self.handler_errors)

    # -- link health -----------------------------------------------------------------------------------

    def gcs_heartbeat_s(self, link: MavlinkUdp) -> float | None:
        """Wall time (``wall_clock`` s) of the last ground-station HEARTBEAT on ``link``; None if never."""
        return self._gcs_heartbeat_s.get(link)

    def gcs_heartbeat_age_s(self) -> float:
        """Wall seconds since the newest ground-station HEARTBEAT on any link; inf if none ever came."""
        if not self._gcs_heartbeat_s:
            return float("inf")
        return self._wall_clock() - max(self._gcs_heartbeat_s.values())

    @property
    def stats(self) -> LinkStats:
        """Counters summed over all links (``malformed_dropped`` and ``drop_rate`` feed SYS_STATUS)."""
        total = LinkStats()
        for link in self.links:
            s = link.stats
            total.datagrams_received += s.datagrams_received
            total.messages_received += s.messages_received
            total.messages_sent += s.messages_sent
            total.malformed_dropped += s.malformed_dropped
            total.signing_rejected += s.signing_rejected
            total.foreign_dropped += s.foreign_dropped
            total.send_errors += s.send_errors
        return total
