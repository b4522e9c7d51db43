"""The MAVLink mission protocol for every mission type (:class:`MissionServer`): upload, download and
clear of the mission, the fence and the rally points, and, for the mission, the current item
(MISSION_SET_CURRENT, MISSION_CURRENT, MISSION_ITEM_REACHED).

The lists live in a :class:`~.mission_store.MissionStore`; what each type accepts is
:mod:`.mission_items`. The current mission item is not the server's: it belongs to the flight logic
that flies the mission (:class:`MissionFlight`, in the autopilot the commander and its mission
executor). The server hands a ground station's MISSION_SET_CURRENT to it and reports its value.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass, field
from typing import Protocol

from autopilot.navigation import modes
from autopilot.navigation.events import CommandOutcome
from autopilot.navigation.modes import FlightMode
from autopilot.services.links import LinkSet
from autopilot.services.mission_items import (
    ItemSequence,
    MissionType,
    item_from_message,
    item_message,
    result_name,
)
from autopilot.services.mission_store import MissionStore
from autopilot.services.statustext import StatusText
from autopilot.topics import MissionItem
from flightkit.mavfields import UINT16_MAX
from flightkit.transport import MavlinkUdp, mavlink

logger = logging.getLogger(__name__)

MISSION_MODE_ACTIVE, MISSION_MODE_SUSPENDED = 1, 2  # MISSION_CURRENT.mission_mode


class MissionFlight(Protocol):
    """What flies the mission and so owns its current item (the autopilot's
    :class:`~autopilot.navigation.commander.Commander`)."""

    @property
    def mission_current_seq(self) -> int:
        """The item being flown, or to be flown next (0 without a mission)."""
        ...

    @property
    def mission_state(self) -> int:
        """MISSION_STATE of the mission."""
        ...

    @property
    def mode(self) -> FlightMode:
        """The flight mode (in AUTO.MISSION the mission is flown, else it is suspended)."""
        ...

    def set_mission_current(self, seq: int) -> CommandOutcome:
        """Make item ``seq`` current (a mission in flight continues from it), or say why not."""
        ...


def _list_type(mission_type: int) -> MissionType | None:
    """The stored list a message's mission_type names (None: ALL or an unknown type)."""
    try:
        return MissionType(mission_type)
    except ValueError:
        return None


Partner = tuple[MavlinkUdp, int, int]  # link, system id, component id of the ground station


@dataclass
class _Upload:
    partner: Partner
    mission_type: MissionType
    count: int
    sequence: ItemSequence
    items: list[MissionItem] = field(default_factory=list)
    legacy: bool = False  # the partner sends MISSION_ITEM: request with MISSION_REQUEST
    retries: int = 0
    timer: asyncio.TimerHandle | None = None


@dataclass(frozen=True)
class _LastAck:
    """The end of the last upload, answered again if the partner's items show it lost our ACK."""

    partner: Partner
    mission_type: MissionType
    result: int


class MissionServer:
    """The MAVLink mission protocol for the lists of a :class:`MissionStore` over a :class:`LinkSet`.

    One upload at a time, whatever its type. Upload timing (wall clock): an item not received
    ``retry_timeout_s`` after its request is requested again; after ``max_retries`` such retries with
    nothing heard from the ground station, the upload is cancelled (MISSION_ACK OPERATION_CANCELLED +
    STATUSTEXT) and the old list stays. Defaults are the spec's (250 ms, 5). Downloads are answered
    request by request, without state.
    """

    def __init__(
        self,
        links: LinkSet,
        store: MissionStore,
        flight: MissionFlight,
        statustext: StatusText,
        retry_timeout_s: float = 0.25,
        max_retries: int = 5,
    ) -> None:
        self._links = links
        self._store = store
        self._flight = flight
        self._statustext = statustext
        self._retry_timeout_s = retry_timeout_s
        self._max_retries = max_retries
        self._upload: _Upload | None = None
        self._last_ack: _LastAck | None = None
        self._reported: tuple[int, int, int, int] | None = None  # the last MISSION_CURRENT sent on change
        links.subscribe("MISSION_COUNT", self._on_count)
        links.subscribe("MISSION_ITEM_INT", self._on_item)
        links.subscribe("MISSION_ITEM", self._on_item)
        links.subscribe("MISSION_REQUEST_LIST", self._on_request_list)
        links.subscribe("MISSION_REQUEST_INT", self._on_request)
        links.subscribe("MISSION_REQUEST", self._on_request)
        links.subscribe("MISSION_ACK", self._on_ack)
        links.subscribe("MISSION_CLEAR_ALL", self._on_clear_all)
        links.subscribe("MISSION_SET_CURRENT", self._on_set_current)

    # -- for the flight logic and telemetry --------------------------------------------------------------

    def mission_current_message(self) -> mavlink.MAVLink_mission_current_message:
        """MISSION_CURRENT now, from the flight's current item and state (also the 1 Hz stream's
        builder); total is UINT16_MAX and the state NO_MISSION without a mission."""
        items = self._store.items(MissionType.MISSION)
        flight = self._flight
        state = flight.mission_state if items else mavlink.MISSION_STATE_NO_MISSION
        total = len(items) if items else UINT16_MAX
        mission_mode = MISSION_MODE_ACTIVE if flight.mode == modes.MISSION else MISSION_MODE_SUSPENDED
        return mavlink.MAVLink_mission_current_message(flight.mission_current_seq, total, state, mission_mode)

    def report_progress(self) -> None:
        """Broadcast MISSION_CURRENT if the flight's current item, mission state or mode changed."""
        msg = self.mission_current_message()
        if (msg.seq, msg.total, msg.mission_state, msg.mission_mode) != self._reported:
            self._send_current(msg)

    def item_reached(self, seq: int) -> None:
        """Broadcast MISSION_ITEM_REACHED for item ``seq``."""
        self._links.send(mavlink.MAVLink_mission_item_reached_message(seq))

    def close(self) -> None:
        """Drop an upload in progress (its timer with it)."""
        self._end_upload()

    def _send_current(self, msg: mavlink.MAVLink_mission_current_message) -> None:
        self._reported = (msg.seq, msg.total, msg.mission_state, msg.mission_mode)
        self._links.send(msg)

    def _take(self, mission_type: MissionType, items: list[MissionItem], link: MavlinkUdp) -> None:
        """Store a new list; tell ``link`` if it could not be saved; a new mission is reported."""
        self._store.replace(mission_type, items)
        if self._store.save_error is not None:
            self._statustext.send(mavlink.MAV_SEVERITY_ERROR, self._store.save_error, link)
        if mission_type == MissionType.MISSION:
            self._send_current(self.mission_current_message())

    # -- upload ------------------------------------------------------------------------------------------

    def _on_count(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        if self._upload is not None and self._upload.partner != partner:
            self._ack(partner, mavlink.MAV_MISSION_DENIED, msg.mission_type)  # busy with another station
            return
        self._end_upload()
        mission_type = _list_type(msg.mission_type)
        if mission_type is None:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
        elif msg.count > self._store.max_items:
            self._finish(partner, mission_type, mavlink.MAV_MISSION_NO_SPACE)
        elif msg.count == 0:
            self._take(mission_type, [], link)
            self._finish(partner, mission_type, mavlink.MAV_MISSION_ACCEPTED)
        else:
            self._upload = _Upload(partner, mission_type, msg.count, ItemSequence(mission_type))
            self._request_next()

    def _on_item(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        up = self._upload
        if up is None or up.partner != partner:
            last = self._last_ack
            if last is not None and last.partner == partner:  # our final ACK was lost
                self._ack(partner, last.result, last.mission_type)
            return
        up.retries = 0
        up.legacy = msg.get_type() == "MISSION_ITEM"
        if msg.seq != len(up.items) or msg.mission_type != up.mission_type:
            self._request_next()  # out of sequence or of another type: dropped, the expected one asked again
            return
        item = item_from_message(msg)
        rejection = up.sequence.add(item)
        if rejection is None and len(up.items) + 1 == up.count:
            rejection = up.sequence.end()
        if rejection is not None:
            self._statustext.warning(f"{up.mission_type.label} {rejection}", link)
            self._finish(partner, up.mission_type, rejection.result)
            return
        up.items.append(item)
        if len(up.items) < up.count:
            self._request_next()
            return
        self._take(up.mission_type, up.items, link)
        self._finish(partner, up.mission_type, mavlink.MAV_MISSION_ACCEPTED)

    def _request_next(self) -> None:
        up = self._upload
        assert up is not None
        link, system, component = up.partner
        if up.legacy:
            kind = mavlink.MAVLink_mission_request_message
        else:
            kind = mavlink.MAVLink_mission_request_int_message
        self._links.reply(link, kind(system, component, len(up.items), int(up.mission_type)))
        if up.timer is not None:
            up.timer.cancel()
        up.timer = asyncio.get_running_loop().call_later(self._retry_timeout_s, self._on_timeout)

    def _on_timeout(self) -> None:
        up = self._upload
        if up is None:
            return
        up.timer = None
        if up.retries >= self._max_retries:
            what = up.mission_type.label
            self._statustext.warning(f"{what} upload timed out at item {len(up.items)}", up.partner[0])
            self._finish(up.partner, up.mission_type, mavlink.MAV_MISSION_OPERATION_CANCELLED)
            return
        up.retries += 1
        self._request_next()

    def _finish(self, partner: Partner, mission_type: MissionType, result: int) -> None:
        self._end_upload()
        self._last_ack = _LastAck(partner, mission_type, result)
        self._ack(partner, result, mission_type)

    def _end_upload(self) -> None:
        if self._upload is not None and self._upload.timer is not None:
            self._upload.timer.cancel()
        self._upload = None

    # -- download, clear, current, acks ------------------------------------------------------------------

    def _on_request_list(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = _list_type(msg.mission_type)
        if mission_type is None:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        count = len(self._store.items(mission_type))
        reply = mavlink.MAVLink_mission_count_message(partner[1], partner[2], count, mission_type)
        self._links.reply(link, reply)

    def _on_request(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        """MISSION_REQUEST_INT and legacy MISSION_REQUEST, both answered with MISSION_ITEM_INT."""
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = _list_type(msg.mission_type)
        if mission_type is None:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        items = self._store.items(mission_type)
        if not 0 <= msg.seq < len(items):
            self._ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        current = mission_type == MissionType.MISSION and msg.seq == self._flight.mission_current_seq
        self._links.reply(link, item_message(items[msg.seq], mission_type, current, partner[1], partner[2]))

    def _on_ack(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        up = self._upload
        if up is not None and up.partner == (link, msg.get_srcSystem(), msg.get_srcComponent()):
            what = up.mission_type.label
            logger.info("%s upload cancelled by the ground station (%s)", what, result_name(msg.type))
            self._end_upload()

    def _on_clear_all(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        if msg.mission_type == mavlink.MAV_MISSION_TYPE_ALL:
            cleared = list(MissionType)
        elif (mission_type := _list_type(msg.mission_type)) is not None:
            cleared = [mission_type]
        else:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        up = self._upload
        if up is not None and up.partner == partner and up.mission_type in cleared:
            self._end_upload()
        for mission_type in cleared:
            self._take(mission_type, [], link)
        self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)

    def _on_set_current(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        outcome = self._flight.set_mission_current(msg.seq)
        if outcome.accepted:
            self._send_current(self.mission_current_message())  # the answer, even when nothing changed
        else:
            self._statustext.warning(outcome.reason)

    def _ack(self, partner: Partner, result: int, mission_type: int) -> None:
        link, system, component = partner
        self._links.reply(link, mavlink.MAVLink_mission_ack_message(system, component, result, mission_type))
