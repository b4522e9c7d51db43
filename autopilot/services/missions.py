"""Missions: validation of mission items, the persistent :class:`MissionStore` and the MAVLink mission
protocol (:class:`MissionServer`: upload, download, clear, set current, progress messages).

Items are numbered 0…n-1 (home is not item 0). Supported: NAV_WAYPOINT (param1 hold s, param2
acceptance radius m, param4 yaw deg or NaN), NAV_LOITER_TIME (param1 s), NAV_TAKEOFF, NAV_LAND,
NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED (param1 speed type 0…3, param2 m/s, -1 no change, -2 default).
Position items come in GLOBAL (0), GLOBAL_RELATIVE_ALT (3), GLOBAL_INT (5) or
GLOBAL_RELATIVE_ALT_INT (6); in MISSION_ITEM_INT x/y are degE7 in all four (MAVProxy sends 0 and 3
that way), in the legacy MISSION_ITEM they are float degrees. NAV_TAKEOFF / NAV_LAND with x = y = 0
mean "here" (stored as NaN latitude/longitude). Items without a position take any frame.

Every rejection has its MAV_MISSION_RESULT: unknown command UNSUPPORTED, position item in another
frame UNSUPPORTED_FRAME, bad or NaN latitude INVALID_PARAM5_X, longitude INVALID_PARAM6_Y, altitude
INVALID_PARAM7, param1…4 INVALID_PARAM1…4, more than ``max_items`` NO_SPACE. A rejected upload leaves
the stored mission as it was.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.services.commands import CommandRequest, CommandResult, CommandServer
from autopilot.services.links import LinkSet
from autopilot.services.statefile import save_json
from autopilot.services.statustext import StatusText
from autopilot.topics import MissionItem
from flightkit.transport import MavlinkUdp, mavlink

logger = logging.getLogger(__name__)

MISSION_FILE = "mission.json"
MAX_ITEMS = 500
INT32_MAX = 2**31 - 1
ALT_RANGE_M = (-1000.0, 10000.0)  # accepted altitudes (relative or AMSL)
UINT16_MAX = 0xFFFF

NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
NAV_LAND = mavlink.MAV_CMD_NAV_LAND
NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED

POSITION_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF})
_HERE_COMMANDS = frozenset({NAV_LAND, NAV_TAKEOFF})  # may come without latitude/longitude
POSITION_FRAMES = {  # frame -> altitude relative to home
    mavlink.MAV_FRAME_GLOBAL: False,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: True,
    mavlink.MAV_FRAME_GLOBAL_INT: False,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True,
}

ParamRule = Callable[[float], bool] | None


def _within(lo: float, hi: float, *, nan_ok: bool = False, whole: bool = False) -> Callable[[float], bool]:
    def rule(v: float) -> bool:
        if math.isnan(v):
            return nan_ok
        return lo <= v <= hi and (not whole or float(v).is_integer())

    return rule


def _speed_mps(v: float) -> bool:
    return v in (-1.0, -2.0) or 0.0 <= v <= 50.0


_YAW = _within(-360.0, 360.0, nan_ok=True)
PARAM_RULES: dict[int, tuple[ParamRule, ParamRule, ParamRule, ParamRule]] = {  # param1…4; None = unused
    NAV_WAYPOINT: (_within(0.0, 3600.0), _within(0.0, 1000.0), None, _YAW),
    NAV_LOITER_TIME: (_within(0.0, 86400.0), None, None, None),
    NAV_TAKEOFF: (None, None, None, _YAW),
    NAV_LAND: (None, None, None, _YAW),
    NAV_RETURN_TO_LAUNCH: (None, None, None, None),
    DO_CHANGE_SPEED: (_within(0.0, 3.0, whole=True), _speed_mps, None, None),
}
_INVALID_PARAM = (
    mavlink.MAV_MISSION_INVALID_PARAM1,
    mavlink.MAV_MISSION_INVALID_PARAM2,
    mavlink.MAV_MISSION_INVALID_PARAM3,
    mavlink.MAV_MISSION_INVALID_PARAM4,
)


def check_item(item: MissionItem) -> int:
    """MAV_MISSION_ACCEPTED if the autopilot can fly ``item``, else the MAV_MISSION_RESULT saying why."""
    rules = PARAM_RULES.get(item.command)
    if rules is None:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.command in POSITION_COMMANDS:
        if item.frame not in POSITION_FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        here = item.command in _HERE_COMMANDS and math.isnan(item.lat_deg) and math.isnan(item.lon_deg)
        if not here and not -90.0 <= item.lat_deg <= 90.0:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not here and not -180.0 <= item.lon_deg <= 180.0:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if not ALT_RANGE_M[0] <= item.alt_m <= ALT_RANGE_M[1]:
            return mavlink.MAV_MISSION_INVALID_PARAM7
        if item.command == NAV_TAKEOFF and item.alt_relative and item.alt_m <= 0.0:
            return mavlink.MAV_MISSION_INVALID_PARAM7
    for rule, value, code in zip(rules, item.params, _INVALID_PARAM, strict=True):
        if rule is not None and not rule(value):
            return code
    return mavlink.MAV_MISSION_ACCEPTED


def result_name(result: int) -> str:
    """``MAV_MISSION_INVALID_PARAM7`` -> ``INVALID_PARAM7``."""
    return mavlink.enums["MAV_MISSION_RESULT"][result].name.removeprefix("MAV_MISSION_")


def item_from_message(msg: mavlink.MAVLink_message) -> MissionItem:
    """A :class:`MissionItem` from MISSION_ITEM_INT (x/y degE7) or legacy MISSION_ITEM (x/y degrees)."""
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    lat_deg = lon_deg = alt_m = math.nan
    relative = False
    if msg.command in POSITION_COMMANDS:
        if msg.get_type() == "MISSION_ITEM":
            lat_deg, lon_deg = float(msg.x), float(msg.y)
        else:
            lat_deg = math.nan if msg.x == INT32_MAX else msg.x * 1e-7
            lon_deg = math.nan if msg.y == INT32_MAX else msg.y * 1e-7
        if msg.command in _HERE_COMMANDS and lat_deg == 0.0 and lon_deg == 0.0:
            lat_deg = lon_deg = math.nan
        alt_m = float(msg.z)
        relative = POSITION_FRAMES.get(msg.frame, False)
    return MissionItem(
        seq=msg.seq, command=msg.command, frame=msg.frame, params=params, lat_deg=lat_deg, lon_deg=lon_deg,
        alt_m=alt_m, alt_relative=relative, autocontinue=bool(msg.autocontinue),
    )


def item_message(
    item: MissionItem, current: bool, target_system: int, target_component: int
) -> mavlink.MAVLink_mission_item_int_message:
    """MISSION_ITEM_INT for ``item`` (x/y degE7, 0 where there is no position)."""

    def e7(deg: float) -> int:
        return 0 if math.isnan(deg) else round(deg * 1e7)

    alt_m = 0.0 if math.isnan(item.alt_m) else item.alt_m
    return mavlink.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, int(current),
        int(item.autocontinue), *item.params, e7(item.lat_deg), e7(item.lon_deg), alt_m,
        mavlink.MAV_MISSION_TYPE_MISSION,
    )


def _to_json(x: float) -> float | None:
    return None if math.isnan(x) else x


def _from_json(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _item_to_dict(item: MissionItem) -> dict:
    return {
        "seq": item.seq, "command": item.command, "frame": item.frame,
        "params": [_to_json(p) for p in item.params], "lat_deg": _to_json(item.lat_deg),
        "lon_deg": _to_json(item.lon_deg), "alt_m": _to_json(item.alt_m), "alt_relative": item.alt_relative,
        "autocontinue": item.autocontinue,
    }


def _item_from_dict(d: dict) -> MissionItem:
    p1, p2, p3, p4 = (_from_json(p) for p in d["params"])
    return MissionItem(
        seq=int(d["seq"]), command=int(d["command"]), frame=int(d["frame"]), params=(p1, p2, p3, p4),
        lat_deg=_from_json(d["lat_deg"]), lon_deg=_from_json(d["lon_deg"]), alt_m=_from_json(d["alt_m"]),
        alt_relative=bool(d["alt_relative"]), autocontinue=bool(d["autocontinue"]),
    )


class MissionStore:
    """The mission the vehicle flies: validated items, the current item, persisted to mission.json.

    The current item is not persisted: after a restart the mission starts again at item 0.
    """

    def __init__(self, state_dir: Path | None = None, max_items: int = MAX_ITEMS) -> None:
        self.max_items = max_items
        self._items: tuple[MissionItem, ...] = ()
        self._current_seq = 0
        self._items_listeners: list[Callable[[tuple[MissionItem, ...]], None]] = []
        self._current_listeners: list[Callable[[int], None]] = []
        self._path = state_dir / MISSION_FILE if state_dir is not None else None
        self.save_error: str | None = None
        """Why the last save failed (None: saved, or nowhere to save)."""
        if self._path is not None:
            self._load()

    @property
    def items(self) -> tuple[MissionItem, ...]:
        """The items, item k at index k."""
        return self._items

    @property
    def current_seq(self) -> int:
        """The item being flown (or to be flown next); 0 for an empty mission."""
        return self._current_seq

    def add_items_listener(self, listener: Callable[[tuple[MissionItem, ...]], None]) -> None:
        """Call ``listener(items)`` after every new mission (upload or clear)."""
        self._items_listeners.append(listener)

    def add_current_listener(self, listener: Callable[[int], None]) -> None:
        """Call ``listener(seq)`` after every change of the current item."""
        self._current_listeners.append(listener)

    def replace(self, items: Sequence[MissionItem]) -> None:
        """Make ``items`` the mission (current item 0); ValueError if they do not form a valid mission."""
        problem = self._problem(items)
        if problem is not None:
            raise ValueError(problem)
        current_moved = self._current_seq != 0
        self._items, self._current_seq = tuple(items), 0
        self._save()
        self._notify(self._items_listeners, self._items)
        if current_moved:
            self._notify(self._current_listeners, 0)

    def clear(self) -> None:
        """Remove every item."""
        self.replace(())

    def set_current(self, seq: int) -> bool:
        """Make item ``seq`` current; False (nothing changes) if there is no such item."""
        if not 0 <= seq < len(self._items):
            return False
        if seq != self._current_seq:
            self._current_seq = seq
            self._notify(self._current_listeners, seq)
        return True

    @staticmethod
    def _notify(listeners: list, value: object) -> None:
        for listener in listeners:
            try:
                listener(value)
            except Exception:
                logger.exception("mission listener failed")

    def _problem(self, items: Sequence[MissionItem]) -> str | None:
        if len(items) > self.max_items:
            return f"{len(items)} items, at most {self.max_items} fit"
        for k, item in enumerate(items):
            if item.seq != k:
                return f"item {k} has seq {item.seq}"
            if (result := check_item(item)) != mavlink.MAV_MISSION_ACCEPTED:
                return f"item {k}: {result_name(result)}"
        return None

    def _load(self) -> None:
        assert self._path is not None
        try:
            items = [_item_from_dict(d) for d in json.loads(self._path.read_text())["items"]]
        except FileNotFoundError:
            return
        except (OSError, ValueError, KeyError, TypeError) as exc:
            logger.warning("%s unreadable, starting without a mission: %s", self._path, exc)
            return
        if (problem := self._problem(items)) is not None:
            logger.warning("%s ignored: %s", self._path, problem)
            return
        self._items = tuple(items)

    def _save(self) -> None:
        """Write the items (:func:`save_json`); why it failed goes into :attr:`save_error`."""
        if self._path is None:
            return
        items = [_item_to_dict(item) for item in self._items]
        self.save_error = save_json(self._path, {"items": items}, "mission")


Partner = tuple[MavlinkUdp, int, int]  # link, system id, component id of the ground station


@dataclass
class _Upload:
    partner: Partner
    count: int
    items: list[MissionItem] = field(default_factory=list)
    legacy: bool = False  # the partner sends MISSION_ITEM: request with MISSION_REQUEST
    retries: int = 0
    timer: asyncio.TimerHandle | None = None


class MissionServer:
    """The MAVLink mission protocol for one :class:`MissionStore` over a :class:`LinkSet`.

    Upload timing (wall clock): an item not received ``retry_timeout_s`` after its request is
    requested again; after ``max_retries`` such retries with nothing heard from the ground station,
    the upload is cancelled (MISSION_ACK OPERATION_CANCELLED + STATUSTEXT) and the old mission stays.
    Defaults are the spec's (250 ms, 5). Downloads are answered request by request, without state.
    """

    def __init__(
        self,
        links: LinkSet,
        store: MissionStore,
        statustext: StatusText,
        retry_timeout_s: float = 0.25,
        max_retries: int = 5,
    ) -> None:
        self._links = links
        self._store = store
        self._statustext = statustext
        self._retry_timeout_s = retry_timeout_s
        self._max_retries = max_retries
        self._upload: _Upload | None = None
        self._last_ack: tuple[Partner, int] | None = None  # partner and result of the last finished upload
        self._mission_state = mavlink.MISSION_STATE_NOT_STARTED
        self._mission_mode = 0  # 0 unknown, 1 in mission mode, 2 suspended
        links.subscribe("MISSION_COUNT", self._on_count)
        links.subscribe("MISSION_ITEM_INT", self._on_item)
        links.subscribe("MISSION_ITEM", self._on_item)
        links.subscribe("MISSION_REQUEST_LIST", self._on_request_list)
        links.subscribe("MISSION_REQUEST_INT", self._on_request)
        links.subscribe("MISSION_REQUEST", self._on_request)
        links.subscribe("MISSION_ACK", self._on_ack)
        links.subscribe("MISSION_CLEAR_ALL", self._on_clear_all)
        links.subscribe("MISSION_SET_CURRENT", self._on_set_current)
        store.add_items_listener(self._on_new_mission)
        store.add_current_listener(lambda _seq: self._links.send(self.mission_current_message()))

    # -- for the flight logic and telemetry --------------------------------------------------------------

    def mission_current_message(self) -> mavlink.MAVLink_mission_current_message:
        """MISSION_CURRENT now (also the 1 Hz stream's builder); total is UINT16_MAX without a mission."""
        items = self._store.items
        state = self._mission_state if items else mavlink.MISSION_STATE_NO_MISSION
        total = len(items) if items else UINT16_MAX
        seq = self._store.current_seq
        return mavlink.MAVLink_mission_current_message(seq, total, state, self._mission_mode)

    def set_mission_state(self, state: int, mission_mode: int) -> None:
        """Report MISSION_STATE ``state`` and ``mission_mode`` (1 mission mode, 2 suspended) if changed."""
        if (state, mission_mode) != (self._mission_state, self._mission_mode):
            self._mission_state, self._mission_mode = state, mission_mode
            self._links.send(self.mission_current_message())

    def item_reached(self, seq: int) -> None:
        """Broadcast MISSION_ITEM_REACHED for item ``seq``."""
        self._links.send(mavlink.MAVLink_mission_item_reached_message(seq))

    def register_commands(self, commands: CommandServer) -> None:
        """Handle MAV_CMD_DO_SET_MISSION_CURRENT (224) through the store."""
        commands.register(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, self._set_current_command)

    def close(self) -> None:
        """Drop an upload in progress (its timer with it)."""
        self._end_upload()

    def _set_current_command(self, request: CommandRequest) -> CommandResult:
        seq = request.params[0]
        if seq == -1:
            return CommandResult.accepted()
        if not float(seq).is_integer() or not self._store.set_current(int(seq)):
            return CommandResult.denied(f"no mission item {seq:g} ({len(self._store.items)} items)")
        return CommandResult.accepted()

    def _on_new_mission(self, items: tuple[MissionItem, ...]) -> None:
        self._mission_state = mavlink.MISSION_STATE_NOT_STARTED
        self._links.send(self.mission_current_message())

    # -- upload ------------------------------------------------------------------------------------------

    def _on_count(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        if self._upload is not None and self._upload.partner != partner:
            self._ack(partner, mavlink.MAV_MISSION_DENIED, msg.mission_type)  # busy with another station
            return
        self._end_upload()
        if msg.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
        elif msg.count > self._store.max_items:
            self._finish(partner, mavlink.MAV_MISSION_NO_SPACE)
        elif msg.count == 0:
            self._store.clear()
            self._tell_if_unsaved(link)
            self._finish(partner, mavlink.MAV_MISSION_ACCEPTED)
        else:
            self._upload = _Upload(partner, msg.count)
            self._request_next()

    def _on_item(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        up = self._upload
        if up is None or up.partner != partner:
            if self._last_ack is not None and self._last_ack[0] == partner:  # our final ACK was lost
                self._ack(partner, self._last_ack[1], mavlink.MAV_MISSION_TYPE_MISSION)
            return
        up.retries = 0
        up.legacy = msg.get_type() == "MISSION_ITEM"
        if msg.seq != len(up.items):  # out of sequence: drop it, ask again for the expected one
            self._request_next()
            return
        item = item_from_message(msg)
        result = check_item(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._statustext.warning(f"mission item {msg.seq} rejected: {result_name(result)}", link)
            self._finish(partner, result)
            return
        up.items.append(item)
        if len(up.items) < up.count:
            self._request_next()
            return
        self._store.replace(up.items)
        self._tell_if_unsaved(link)
        self._finish(partner, mavlink.MAV_MISSION_ACCEPTED)

    def _tell_if_unsaved(self, link: MavlinkUdp) -> None:
        """A STATUSTEXT error to ``link`` if the mission just taken could not be saved."""
        if self._store.save_error is not None:
            self._statustext.send(mavlink.MAV_SEVERITY_ERROR, self._store.save_error, link)

    def _request_next(self) -> None:
        up = self._upload
        assert up is not None
        link, system, component = up.partner
        if up.legacy:
            kind = mavlink.MAVLink_mission_request_message
        else:
            kind = mavlink.MAVLink_mission_request_int_message
        self._links.reply(link, kind(system, component, len(up.items), mavlink.MAV_MISSION_TYPE_MISSION))
        if up.timer is not None:
            up.timer.cancel()
        up.timer = asyncio.get_running_loop().call_later(self._retry_timeout_s, self._on_timeout)

    def _on_timeout(self) -> None:
        up = self._upload
        if up is None:
            return
        up.timer = None
        if up.retries >= self._max_retries:
            self._statustext.warning(f"mission upload timed out at item {len(up.items)}", up.partner[0])
            self._finish(up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED)
            return
        up.retries += 1
        self._request_next()

    def _finish(self, partner: Partner, result: int) -> None:
        self._end_upload()
        self._last_ack = (partner, result)
        self._ack(partner, result, mavlink.MAV_MISSION_TYPE_MISSION)

    def _end_upload(self) -> None:
        if self._upload is not None and self._upload.timer is not None:
            self._upload.timer.cancel()
        self._upload = None

    # -- download, clear, current, acks ------------------------------------------------------------------

    def _on_request_list(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        if msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            count = len(self._store.items)
        elif msg.mission_type in (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY):
            count = 0
        else:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        reply = mavlink.MAVLink_mission_count_message(partner[1], partner[2], count, msg.mission_type)
        self._links.reply(link, reply)

    def _on_request(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        """MISSION_REQUEST_INT and legacy MISSION_REQUEST, both answered with MISSION_ITEM_INT."""
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        items = self._store.items if msg.mission_type == mavlink.MAV_MISSION_TYPE_MISSION else ()
        if not 0 <= msg.seq < len(items):
            self._ack(partner, mavlink.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        current = msg.seq == self._store.current_seq
        self._links.reply(link, item_message(items[msg.seq], current, partner[1], partner[2]))

    def _on_ack(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        up = self._upload
        if up is not None and up.partner == (link, msg.get_srcSystem(), msg.get_srcComponent()):
            logger.info("mission upload cancelled by the ground station (%s)", result_name(msg.type))
            self._end_upload()

    def _on_clear_all(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        partner = (link, msg.get_srcSystem(), msg.get_srcComponent())
        known = (
            mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_FENCE,
            mavlink.MAV_MISSION_TYPE_RALLY, mavlink.MAV_MISSION_TYPE_ALL,
        )
        if msg.mission_type not in known:
            self._ack(partner, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if msg.mission_type in (mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            if self._upload is not None and self._upload.partner == partner:
                self._end_upload()
            self._store.clear()
            self._tell_if_unsaved(link)
        self._ack(partner, mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)

    def _on_set_current(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        before = self._store.current_seq
        if not self._store.set_current(msg.seq):
            self._statustext.warning(f"no mission item {msg.seq} ({len(self._store.items)} items)")
        elif self._store.current_seq == before:  # unchanged: the listener sent nothing, answer anyway
            self._links.send(self.mission_current_message())

    def _ack(self, partner: Partner, result: int, mission_type: int) -> None:
        link, system, component = partner
        self._links.reply(link, mavlink.MAVLink_mission_ack_message(system, component, result, mission_type))
