"""Mission items by mission type: what each type accepts, and the MISSION_ITEM_INT codec.

Three types (MAV_MISSION_TYPE, :class:`MissionType`), each a list numbered 0…n-1 (home is not item 0):

- MISSION: NAV_WAYPOINT (param1 hold s, param2 acceptance radius m, param4 yaw deg or NaN),
  NAV_LOITER_TIME (param1 s), NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED (param1
  speed type 0…3, param2 m/s, -1 no change, -2 default). NAV_TAKEOFF / NAV_LAND with x = y = 0 mean
  "here" (stored as NaN latitude/longitude).
- FENCE (PX4's geofence items): NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION (param1 vertex
  count >= 3, the same on each vertex; a polygon's vertices come one after another; inclusion param2
  = group, the same on each vertex), NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION (param1 radius m > 0;
  inclusion param2 = group), NAV_FENCE_RETURN_POINT (at most one, with an altitude). Vertex and
  circle altitudes are unused and not checked.
- RALLY: NAV_RALLY_POINT (position and altitude).

Position items come in GLOBAL (0), GLOBAL_RELATIVE_ALT (3), GLOBAL_INT (5) or
GLOBAL_RELATIVE_ALT_INT (6); in MISSION_ITEM_INT x/y are degE7 in all four (MAVProxy sends 0 and 3
that way), in the legacy MISSION_ITEM they are float degrees. Items without a position take any frame.

Every rejection has its MAV_MISSION_RESULT: a command the type does not hold UNSUPPORTED, a position
item in another frame UNSUPPORTED_FRAME, bad or NaN latitude INVALID_PARAM5_X, longitude
INVALID_PARAM6_Y, altitude INVALID_PARAM7, param1…4 INVALID_PARAM1…4 (a polygon whose vertices
disagree on their count or group, or that ends short of its count: INVALID_PARAM1 / INVALID_PARAM2),
a second fence return point ERROR.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum

from autopilot.topics import MissionItem
from flightkit.mavfields import INT32_MAX  # MISSION_ITEM_INT x/y "not given"
from flightkit.transport import mavlink

ALT_RANGE_M = (-1000.0, 10000.0)  # accepted altitudes (relative or AMSL)
MAX_RADIUS_M = 1e6


class MissionType(IntEnum):
    """MAV_MISSION_TYPE of a stored list (MAV_MISSION_TYPE_ALL is no list: it only clears them all)."""

    MISSION = mavlink.MAV_MISSION_TYPE_MISSION
    FENCE = mavlink.MAV_MISSION_TYPE_FENCE
    RALLY = mavlink.MAV_MISSION_TYPE_RALLY

    @property
    def label(self) -> str:
        """``mission``, ``fence``, ``rally``: the word in STATUSTEXTs and file names."""
        return self.name.lower()


NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME
NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
NAV_LAND = mavlink.MAV_CMD_NAV_LAND
NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
FENCE_RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
FENCE_POLYGON_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
FENCE_POLYGON_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
FENCE_CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
FENCE_CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RALLY_POINT = mavlink.MAV_CMD_NAV_RALLY_POINT

POLYGON_COMMANDS = frozenset({FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION})
CIRCLE_COMMANDS = frozenset({FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION})
POSITION_COMMANDS = frozenset(
    {NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF, FENCE_RETURN_POINT, RALLY_POINT}
    | POLYGON_COMMANDS | CIRCLE_COMMANDS
)
_HERE_COMMANDS = frozenset({NAV_LAND, NAV_TAKEOFF})  # may come without latitude/longitude
_NO_ALTITUDE = POLYGON_COMMANDS | CIRCLE_COMMANDS  # the altitude field is reserved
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


def _radius_m(v: float) -> bool:
    return 0.0 < v <= MAX_RADIUS_M


_YAW = _within(-360.0, 360.0, nan_ok=True)
_VERTEX_COUNT = _within(3.0, float(INT32_MAX), whole=True)
_GROUP = _within(0.0, 255.0, whole=True)
PARAM_RULES: dict[MissionType, dict[int, tuple[ParamRule, ParamRule, ParamRule, ParamRule]]] = {
    MissionType.MISSION: {  # param1…4; None = unused
        NAV_WAYPOINT: (_within(0.0, 3600.0), _within(0.0, 1000.0), None, _YAW),
        NAV_LOITER_TIME: (_within(0.0, 86400.0), None, None, None),
        NAV_TAKEOFF: (None, None, None, _YAW),
        NAV_LAND: (None, None, None, _YAW),
        NAV_RETURN_TO_LAUNCH: (None, None, None, None),
        DO_CHANGE_SPEED: (_within(0.0, 3.0, whole=True), _speed_mps, None, None),
    },
    MissionType.FENCE: {
        FENCE_POLYGON_INCLUSION: (_VERTEX_COUNT, _GROUP, None, None),
        FENCE_POLYGON_EXCLUSION: (_VERTEX_COUNT, None, None, None),
        FENCE_CIRCLE_INCLUSION: (_radius_m, _GROUP, None, None),
        FENCE_CIRCLE_EXCLUSION: (_radius_m, None, None, None),
        FENCE_RETURN_POINT: (None, None, None, None),
    },
    MissionType.RALLY: {
        RALLY_POINT: (None, None, None, None),
    },
}
_INVALID_PARAM = (
    mavlink.MAV_MISSION_INVALID_PARAM1,
    mavlink.MAV_MISSION_INVALID_PARAM2,
    mavlink.MAV_MISSION_INVALID_PARAM3,
    mavlink.MAV_MISSION_INVALID_PARAM4,
)


def check_item(item: MissionItem, mission_type: MissionType = MissionType.MISSION) -> int:
    """MAV_MISSION_ACCEPTED if a list of ``mission_type`` can hold ``item`` by itself, else the
    MAV_MISSION_RESULT saying why (the rules between items: :class:`ItemSequence`)."""
    rules = PARAM_RULES[mission_type].get(item.command)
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
        if item.command not in _NO_ALTITUDE and not ALT_RANGE_M[0] <= item.alt_m <= ALT_RANGE_M[1]:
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


@dataclass(frozen=True)
class Rejection:
    """Why an item (``seq``) cannot be taken: its MAV_MISSION_RESULT and, where the code alone does
    not say it, a few words."""

    seq: int
    result: int
    detail: str = ""

    def __str__(self) -> str:
        text = f"item {self.seq} rejected: {result_name(self.result)}"
        return f"{text} ({self.detail})" if self.detail else text


class ItemSequence:
    """The items of one list checked in order, each by itself (:func:`check_item`) and against those
    before it: a fence polygon's vertices come one after another with the same count (and group),
    and a fence has at most one return point."""

    def __init__(self, mission_type: MissionType) -> None:
        self.mission_type = mission_type
        self._count = 0
        self._polygon: MissionItem | None = None  # the first vertex of a polygon still short of vertices
        self._vertices_left = 0
        self._has_return_point = False

    def add(self, item: MissionItem) -> Rejection | None:
        """Take the next item (its seq must be the number taken so far: the caller checks the order)."""
        result = check_item(item, self.mission_type)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            return Rejection(item.seq, result)
        if (rejection := self._against_polygon(item)) is not None:
            return rejection
        if item.command == FENCE_RETURN_POINT:
            if self._has_return_point:
                return Rejection(item.seq, mavlink.MAV_MISSION_ERROR, "a second fence return point")
            self._has_return_point = True
        self._count += 1
        return None

    def end(self) -> Rejection | None:
        """The list ends here: a polygon short of its vertices is rejected (at the last item)."""
        return self._short_polygon(self._count - 1)

    def _against_polygon(self, item: MissionItem) -> Rejection | None:
        first = self._polygon
        if first is None or item.command != first.command:
            if (short := self._short_polygon(item.seq)) is not None:
                return short
            if item.command in POLYGON_COMMANDS:
                self._polygon, self._vertices_left = item, int(item.params[0]) - 1
            return None
        if item.params[0] != first.params[0]:
            why = f"vertex count {item.params[0]:g}, item {first.seq} began a polygon of {first.params[0]:g}"
            return Rejection(item.seq, mavlink.MAV_MISSION_INVALID_PARAM1, why)
        if item.command == FENCE_POLYGON_INCLUSION and item.params[1] != first.params[1]:
            why = f"group {item.params[1]:g}, item {first.seq} began a polygon of group {first.params[1]:g}"
            return Rejection(item.seq, mavlink.MAV_MISSION_INVALID_PARAM2, why)
        self._vertices_left -= 1
        if self._vertices_left == 0:
            self._polygon = None
        return None

    def _short_polygon(self, seq: int) -> Rejection | None:
        first = self._polygon
        if first is None or self._vertices_left == 0:
            return None
        count = int(first.params[0])
        why = f"the polygon from item {first.seq} has {count - self._vertices_left} of its {count} vertices"
        return Rejection(seq, mavlink.MAV_MISSION_INVALID_PARAM1, why)


def first_rejection(mission_type: MissionType, items: Sequence[MissionItem]) -> Rejection | None:
    """The first reason ``items`` (numbered 0…n-1) cannot be a list of ``mission_type``, or None."""
    sequence = ItemSequence(mission_type)
    for k, item in enumerate(items):
        if item.seq != k:
            return Rejection(k, mavlink.MAV_MISSION_INVALID_SEQUENCE, f"item {k} has seq {item.seq}")
        if (rejection := sequence.add(item)) is not None:
            return rejection
    return sequence.end()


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
    item: MissionItem, mission_type: MissionType, current: bool, target_system: int, target_component: int
) -> mavlink.MAVLink_mission_item_int_message:
    """MISSION_ITEM_INT for ``item`` of a ``mission_type`` list (x/y degE7, 0 where there is no position)."""

    def e7(deg: float) -> int:
        return 0 if math.isnan(deg) else round(deg * 1e7)

    alt_m = 0.0 if math.isnan(item.alt_m) else item.alt_m
    return mavlink.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, int(current),
        int(item.autocontinue), *item.params, e7(item.lat_deg), e7(item.lon_deg), alt_m, int(mission_type),
    )
