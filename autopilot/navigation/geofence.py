"""The geofence (PX4's): where the vehicle may fly, the breach check on the estimate, the predicted
breach, and whether a path stays inside (pure geometry, no I/O).

**Zones** come from the fence items of the mission protocol (mission_type FENCE): polygons
(NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION, 5001/5002; param1 the vertex count, the vertices
one after another) and circles (NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION, 5003/5004; param1 the
radius, m); an inclusion's param2 is its group. As MAVLink says: the vehicle must be inside every
inclusion zone of at least one group, and outside every exclusion zone. Geometry is on the local
north/east plane (m); the caller converts latitude/longitude with its frame's origin
(:func:`zones_from_items`). Altitudes of fence items are not used (PX4 ignores them too).

**Limits from home**: GF_MAX_HOR_DIST (horizontal distance) and GF_MAX_VER_DIST (height above home);
0 turns each off.

**Prediction** (GF_PREDICT): the check also asks whether the vehicle could still stop inside, from
where it would come to rest if it began to brake now with the motion limits of the auto modes
(:func:`stopping_point`): ``p + v (t_lag + a / 2j) + v |v| / 2a`` per axis direction, horizontally
with MPC_ACC_HOR / MPC_JERK_AUTO and vertically (climbing) with MPC_ACC_DOWN_MAX / MPC_JERK_VERT.
``t_lag`` (:data:`BRAKE_LAG_S`) is the step that notices it plus the controllers' lag behind the
braking reference. A hold triggered on the prediction therefore stops inside the line.

**Paths** (:meth:`Geofence.path_violation`): each straight leg of a path is tested exactly (the
parts of the leg inside each zone as intervals of its length), so a mission or reposition that would
cross an exclusion zone or leave the inclusion zones is refused before it starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from autopilot.paramspec import param
from autopilot.topics import MissionItem

Vec3 = tuple[float, float, float]
NorthEast = tuple[float, float]
Interval = tuple[float, float]

BRAKE_LAG_S = 0.5
"""Seconds of motion counted before the braking starts to bite: one 50 Hz step to notice, the rest
for the estimate's and the controller's lag behind the braking reference. A margin, chosen on the
safe side: in tests/e2e/test_geofence.py the MPC, streamed outwards at 2 m/s, was held at 14.1 m by
a 15 m limit (predicted stop 2.5 m after the trigger, 1.6 m flown)."""
_EPS = 1e-9

POLYGON_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLYGON_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT


class FenceAction(IntEnum):
    """Values of GF_ACTION (PX4's numbering)."""

    NONE = 0
    WARN = 1
    HOLD = 2
    RETURN = 3
    TERMINATE = 4
    LAND = 5


@dataclass
class GeofenceConfig:
    """The geofence's action and limits (PX4's names)."""

    action: int = param(
        "GF_ACTION", FenceAction.HOLD.value, 0, 5, "",
        "Geofence breach: 0 none, 1 warning, 2 hold, 3 return, 4 terminate, 5 land",
        is_int=True,
    )
    max_hor_dist_m: float = param(
        "GF_MAX_HOR_DIST", 0.0, 0.0, 10000.0, "m", "Largest horizontal distance from home; 0: no limit"
    )
    max_ver_dist_m: float = param(
        "GF_MAX_VER_DIST", 0.0, 0.0, 10000.0, "m", "Largest height above home; 0: no limit"
    )
    predict: int = param(
        "GF_PREDICT", 1, 0, 1, "",
        "1: a breach is where the vehicle would stop if it braked now (it stops inside); 0: where it is",
        is_int=True,
    )


@dataclass(frozen=True)
class Polygon:
    """A polygon zone: vertices on the north/east plane (m), in order."""

    vertices_ne_m: tuple[NorthEast, ...]
    inclusion: bool
    group: int = 0

    def contains(self, p: NorthEast) -> bool:
        """Whether ``p`` is inside (even-odd rule; points on an edge may go either way)."""
        x, y = p
        inside = False
        vs = self.vertices_ne_m
        for (x1, y1), (x2, y2) in zip(vs, vs[1:] + vs[:1], strict=True):
            if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
                inside = not inside
        return inside

    def inside_intervals(self, a: NorthEast, b: NorthEast) -> list[Interval]:
        """The parts of the segment a→b inside, as fractions of its length."""
        cuts = [0.0, 1.0]
        vs = self.vertices_ne_m
        for c, d in zip(vs, vs[1:] + vs[:1], strict=True):
            t = _crossing(a, b, c, d)
            if t is not None:
                cuts.append(t)
        cuts.sort()
        spans = []
        for t0, t1 in zip(cuts, cuts[1:], strict=False):
            if t1 - t0 > _EPS and self.contains(_lerp(a, b, 0.5 * (t0 + t1))):
                spans.append((t0, t1))
        return spans


@dataclass(frozen=True)
class Circle:
    """A circular zone on the north/east plane (m)."""

    center_ne_m: NorthEast
    radius_m: float
    inclusion: bool
    group: int = 0

    def contains(self, p: NorthEast) -> bool:
        """Whether ``p`` is inside or on the circle."""
        return math.dist(p, self.center_ne_m) <= self.radius_m

    def inside_intervals(self, a: NorthEast, b: NorthEast) -> list[Interval]:
        """The part of the segment a→b inside, as fractions of its length."""
        dx, dy = b[0] - a[0], b[1] - a[1]
        fx, fy = a[0] - self.center_ne_m[0], a[1] - self.center_ne_m[1]
        qa = dx * dx + dy * dy
        qc = fx * fx + fy * fy - self.radius_m * self.radius_m
        if qa < _EPS:
            return [(0.0, 1.0)] if qc <= 0.0 else []
        qb = 2.0 * (fx * dx + fy * dy)
        disc = qb * qb - 4.0 * qa * qc
        if disc <= 0.0:
            return []
        root = math.sqrt(disc)
        t0, t1 = max(0.0, (-qb - root) / (2.0 * qa)), min(1.0, (-qb + root) / (2.0 * qa))
        return [(t0, t1)] if t1 > t0 else []


Zone = Polygon | Circle


@dataclass(frozen=True)
class FenceZones:
    """The zones of an uploaded fence (empty: none uploaded)."""

    zones: tuple[Zone, ...] = ()
    return_point: MissionItem | None = None

    def __bool__(self) -> bool:
        return bool(self.zones)


def zones_from_items(
    items: Sequence[MissionItem], to_ne: Callable[[float, float], NorthEast]
) -> FenceZones:
    """The zones of fence items, their latitude/longitude (deg) placed by ``to_ne`` (→ north, east m);
    ``ValueError`` naming the item when the list is not a fence (a polygon short of vertices, fewer
    than 3 vertices, a radius <= 0, a command that is no fence item)."""
    zones: list[Zone] = []
    return_point = None
    i = 0
    while i < len(items):
        item = items[i]
        kind = item.command
        if kind in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            count = item.params[0]
            if not (math.isfinite(count) and count >= 3 and float(count).is_integer()):
                raise ValueError(f"fence item {item.seq}: a polygon needs >= 3 vertices, not {count:g}")
            vertices = items[i:i + int(count)]
            if len(vertices) < count or any(v.command != kind or v.params[0] != count for v in vertices):
                raise ValueError(f"fence item {item.seq}: polygon of {int(count)} vertices is cut short")
            corners = tuple(to_ne(v.lat_deg, v.lon_deg) for v in vertices)
            zones.append(Polygon(corners, kind == POLYGON_INCLUSION, _group(item)))
            i += int(count)
            continue
        if kind in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            radius = item.params[0]
            if not (math.isfinite(radius) and radius > 0.0):
                raise ValueError(f"fence item {item.seq}: circle radius {radius:g} m is not > 0")
            centre = to_ne(item.lat_deg, item.lon_deg)
            zones.append(Circle(centre, radius, kind == CIRCLE_INCLUSION, _group(item)))
        elif kind == RETURN_POINT:
            return_point = item
        else:
            raise ValueError(f"fence item {item.seq}: command {kind} is not a fence item")
        i += 1
    return FenceZones(tuple(zones), return_point)


def _group(item: MissionItem) -> int:
    g = item.params[1]
    return int(g) if item.command in (POLYGON_INCLUSION, CIRCLE_INCLUSION) and math.isfinite(g) else 0


@dataclass(frozen=True)
class Braking:
    """How the vehicle would brake (the auto modes' limits): horizontal acceleration and jerk, and the
    vertical ones of stopping a climb."""

    acc_xy_mps2: float
    jerk_xy_mps3: float
    acc_down_mps2: float
    jerk_z_mps3: float
    lag_s: float = BRAKE_LAG_S


def stopping_point(pos_ned_m: Vec3, vel_ned_mps: Vec3, braking: Braking) -> Vec3:
    """Where a vehicle at ``pos_ned_m`` moving at ``vel_ned_mps`` comes to rest if it brakes now: the
    horizontal speed along its direction, the vertical climb (a descent is not predicted: nothing
    limits it but the ground)."""
    n, e, d = pos_ned_m
    vn, ve, vd = vel_ned_mps
    speed = math.hypot(vn, ve)
    b = braking
    if speed > 0.0:
        run_m = _stopping_distance_m(speed, b.acc_xy_mps2, b.jerk_xy_mps3, b.lag_s)
        n, e = n + vn / speed * run_m, e + ve / speed * run_m
    if vd < 0.0:  # climbing
        d -= _stopping_distance_m(-vd, b.acc_down_mps2, b.jerk_z_mps3, b.lag_s)
    return (n, e, d)


def _stopping_distance_m(speed_mps: float, acc_mps2: float, jerk_mps3: float, lag_s: float) -> float:
    """Distance (m) to stop from ``speed_mps`` after ``lag_s``, the deceleration ramped up at
    ``jerk_mps3`` to ``acc_mps2``: v (t_lag + a / 2j) + v² / 2a."""
    return speed_mps * (lag_s + acc_mps2 / (2.0 * jerk_mps3)) + speed_mps * speed_mps / (2.0 * acc_mps2)


@dataclass(frozen=True)
class Breach:
    """A fence breach: what is breached and whether only the prediction is outside yet."""

    what: str
    """e.g. "outside the fence", "maximum altitude 20 m"."""
    vertical: bool
    """The height limit (FENCE_BREACH_MAXALT), else the horizontal ones (FENCE_BREACH_BOUNDARY)."""
    predicted: bool
    """The vehicle is still inside; where it would stop is not."""

    @property
    def breach_type(self) -> int:
        """FENCE_STATUS.breach_type."""
        return mavlink.FENCE_BREACH_MAXALT if self.vertical else mavlink.FENCE_BREACH_BOUNDARY

    def __str__(self) -> str:
        return f"{self.what} ahead" if self.predicted else self.what


@dataclass(frozen=True)
class FenceStatus:
    """What FENCE_STATUS reports: whether breached now, how many breaches, the latest's type and time."""

    breached: bool = False
    breach_count: int = 0
    breach_type: int = mavlink.FENCE_BREACH_NONE
    breach_time_us: int = 0


@dataclass
class Geofence:
    """Zones and limits around home; :attr:`enabled` follows MAV_CMD_DO_FENCE_ENABLE."""

    zones: FenceZones = field(default_factory=FenceZones)
    config: GeofenceConfig = field(default_factory=GeofenceConfig)
    enabled: bool = True

    @property
    def active(self) -> bool:
        """Enabled and something to enforce (zones, or a limit from home)."""
        c = self.config
        return self.enabled and (bool(self.zones) or c.max_hor_dist_m > 0.0 or c.max_ver_dist_m > 0.0)

    def violation(self, pos_ned_m: Vec3, home_ned_m: Vec3) -> tuple[str, bool] | None:
        """(what, vertical) the point breaches, or None inside (also while not :attr:`active`)."""
        if not self.active:
            return None
        c = self.config
        height_m = home_ned_m[2] - pos_ned_m[2]
        if c.max_ver_dist_m > 0.0 and height_m > c.max_ver_dist_m:
            return f"maximum altitude {c.max_ver_dist_m:g} m", True
        ne = (pos_ned_m[0], pos_ned_m[1])
        if c.max_hor_dist_m > 0.0 and math.dist(ne, home_ned_m[:2]) > c.max_hor_dist_m:
            return f"maximum distance {c.max_hor_dist_m:g} m", False
        if any(not z.inclusion and z.contains(ne) for z in self.zones.zones):
            return "inside an exclusion zone", False
        groups = self._inclusion_groups()
        if groups and not any(all(z.contains(ne) for z in g) for g in groups.values()):
            return "outside the fence", False
        return None

    def check(
        self, pos_ned_m: Vec3, vel_ned_mps: Vec3, home_ned_m: Vec3, braking: Braking
    ) -> Breach | None:
        """The breach at the estimate, or (GF_PREDICT) where the vehicle would stop; None: inside."""
        now = self.violation(pos_ned_m, home_ned_m)
        if now is not None:
            return Breach(now[0], now[1], predicted=False)
        if not self.config.predict or not self.active:
            return None
        ahead = self.violation(stopping_point(pos_ned_m, vel_ned_mps, braking), home_ned_m)
        return Breach(ahead[0], ahead[1], predicted=True) if ahead is not None else None

    def path_violation(self, points_ned_m: Sequence[Vec3], home_ned_m: Vec3) -> tuple[int, str] | None:
        """(leg, what) of the first leg points[k] → points[k+1] (leg k+1; leg 0: the first point
        itself) that leaves the fence, or None when the whole path stays inside."""
        if not self.active or not points_ned_m:
            return None
        start = self.violation(points_ned_m[0], home_ned_m)
        if start is not None:
            return 0, start[0]
        for k, (a, b) in enumerate(zip(points_ned_m, points_ned_m[1:], strict=False)):
            what = self._leg_violation(a, b, home_ned_m)
            if what is not None:
                return k + 1, what
        return None

    def _leg_violation(self, a: Vec3, b: Vec3, home: Vec3) -> str | None:
        c = self.config
        if c.max_ver_dist_m > 0.0 and max(home[2] - a[2], home[2] - b[2]) > c.max_ver_dist_m:
            return f"maximum altitude {c.max_ver_dist_m:g} m"
        a2, b2 = (a[0], a[1]), (b[0], b[1])
        if c.max_hor_dist_m > 0.0:  # a disc is convex: both ends inside is enough
            if max(math.dist(a2, home[:2]), math.dist(b2, home[:2])) > c.max_hor_dist_m:
                return f"maximum distance {c.max_hor_dist_m:g} m"
        for z in self.zones.zones:
            if z.inclusion:
                continue
            if z.contains(a2) or z.contains(b2):
                return "inside an exclusion zone"
            if any(t1 - t0 > _EPS for t0, t1 in z.inside_intervals(a2, b2)):
                return "crosses an exclusion zone"
        groups = self._inclusion_groups()
        if groups:
            per_group = [_intersection([z.inside_intervals(a2, b2) for z in g]) for g in groups.values()]
            if not _covers(_union([span for spans in per_group for span in spans])):
                return "leaves the fence"
        return None

    def _inclusion_groups(self) -> dict[int, list[Zone]]:
        groups: dict[int, list[Zone]] = {}
        for z in self.zones.zones:
            if z.inclusion:
                groups.setdefault(z.group, []).append(z)
        return groups


def _lerp(a: NorthEast, b: NorthEast, t: float) -> NorthEast:
    return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t)


def _crossing(a: NorthEast, b: NorthEast, c: NorthEast, d: NorthEast) -> float | None:
    """The fraction along a→b where it crosses the segment c→d, or None (parallel or apart)."""
    rx, ry = b[0] - a[0], b[1] - a[1]
    sx, sy = d[0] - c[0], d[1] - c[1]
    denom = rx * sy - ry * sx
    if abs(denom) < _EPS:
        return None
    qx, qy = c[0] - a[0], c[1] - a[1]
    t = (qx * sy - qy * sx) / denom
    u = (qx * ry - qy * rx) / denom
    return t if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0 else None


def _intersection(sets: list[list[Interval]]) -> list[Interval]:
    """The intersection of several unions of intervals."""
    result = [(0.0, 1.0)]
    for spans in sets:
        result = [
            (max(a0, b0), min(a1, b1)) for a0, a1 in result for b0, b1 in spans if min(a1, b1) > max(a0, b0)
        ]
    return result


def _union(spans: list[Interval]) -> list[Interval]:
    merged: list[Interval] = []
    for t0, t1 in sorted(spans):
        if merged and t0 <= merged[-1][1] + _EPS:
            merged[-1] = (merged[-1][0], max(merged[-1][1], t1))
        else:
            merged.append((t0, t1))
    return merged


def _covers(spans: list[Interval]) -> bool:
    return len(spans) == 1 and spans[0][0] <= _EPS and spans[0][1] >= 1.0 - _EPS
