"""The position reference: straight jerk-limited segments in NED, queued on simulated time.

A :class:`Segment` is a straight line from ``origin_ned`` along the unit ``dir_ned`` with a
:class:`~autopilot.navigation.scurve.Profile1D` giving the distance travelled since ``start_s``.
Legs go from rest to rest (the reference stops at every corner); a descent ends in a steady crawl;
a brake takes whatever the reference was doing to rest as fast as the limits allow. A
:class:`ReferenceQueue` holds the segments in time order, each starting where and when the previous
one ends (or later: the gap is a hold at the corner), so a preview horizon looks across corners.
Times are seconds of simulated time; positions NED metres around home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from autopilot.navigation.scurve import Profile1D, rest_to_rest, velocity_change
from autopilot.topics import ReferenceHorizon
from flightkit.frames import Vec3

_ZERO: Vec3 = (0.0, 0.0, 0.0)
_EPS = 1e-9


class SegmentKind(Enum):
    """What a segment is for (the commander derives the landed state from it)."""

    HOLD = "hold"
    LEG = "leg"
    TAKEOFF = "takeoff"  # a climb that starts on the ground
    DESCENT = "descent"  # a landing descent, ends in a crawl at land speed
    BRAKE = "brake"
    SETPOINT = "setpoint"  # an offboard setpoint: a hold, or motion at constant velocity


@dataclass(frozen=True)
class MotionLimits:
    """Per-axis limits of the reference (horizontal, up, down)."""

    speed_xy_mps: float
    speed_up_mps: float
    speed_down_mps: float
    acc_xy_mps2: float
    acc_up_mps2: float
    acc_down_mps2: float
    jerk_xy_mps3: float
    jerk_z_mps3: float

    def along(self, dir_ned: Vec3) -> tuple[float, float, float]:
        """(speed, acceleration, jerk) limits along the unit direction so that no axis exceeds its own."""
        horizontal = math.hypot(dir_ned[0], dir_ned[1])
        vertical = abs(dir_ned[2])
        up = dir_ned[2] < 0.0
        v = a = j = math.inf
        if horizontal > _EPS:
            v = self.speed_xy_mps / horizontal
            a = self.acc_xy_mps2 / horizontal
            j = self.jerk_xy_mps3 / horizontal
        if vertical > _EPS:
            v = min(v, (self.speed_up_mps if up else self.speed_down_mps) / vertical)
            a = min(a, (self.acc_up_mps2 if up else self.acc_down_mps2) / vertical)
            j = min(j, self.jerk_z_mps3 / vertical)
        return v, a, j


class Segment:
    """Straight-line motion starting at ``start_s`` (mutable: a late vehicle delays what follows)."""

    __slots__ = ("kind", "start_s", "origin_ned", "dir_ned", "profile")

    def __init__(
        self, kind: SegmentKind, start_s: float, origin_ned: Vec3, dir_ned: Vec3, profile: Profile1D
    ):
        self.kind = kind
        self.start_s = start_s
        self.origin_ned = origin_ned
        self.dir_ned = dir_ned
        self.profile = profile

    @property
    def end_s(self) -> float:
        """When the profile's last phase ends (s); a crawl goes on after it."""
        return self.start_s + self.profile.duration_s

    @property
    def end_ned(self) -> Vec3:
        """Where the profile's last phase ends (NED m)."""
        s = self.profile.end_s_m
        o, u = self.origin_ned, self.dir_ned
        return (o[0] + u[0] * s, o[1] + u[1] * s, o[2] + u[2] * s)

    def sample(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        """(position m, velocity m/s, acceleration m/s²) NED at ``t_s``."""
        s, v, a = self.profile.at(t_s - self.start_s)
        o, u = self.origin_ned, self.dir_ned
        return (
            (o[0] + u[0] * s, o[1] + u[1] * s, o[2] + u[2] * s),
            (u[0] * v, u[1] * v, u[2] * v),
            (u[0] * a, u[1] * a, u[2] * a),
        )


def hold_segment(pos_ned: Vec3, start_s: float) -> Segment:
    """Stay at ``pos_ned`` from ``start_s`` on."""
    return Segment(SegmentKind.HOLD, start_s, tuple(map(float, pos_ned)), _ZERO, Profile1D([]))


def leg_segment(
    start_ned: Vec3, end_ned: Vec3, start_s: float, limits: MotionLimits, kind: SegmentKind = SegmentKind.LEG
) -> Segment:
    """Rest-to-rest straight leg from ``start_ned`` to ``end_ned`` within ``limits``."""
    d = (end_ned[0] - start_ned[0], end_ned[1] - start_ned[1], end_ned[2] - start_ned[2])
    length_m = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if length_m < 1e-6:
        return Segment(kind, start_s, tuple(map(float, end_ned)), _ZERO, Profile1D([]))
    u = (d[0] / length_m, d[1] / length_m, d[2] / length_m)
    v, a, j = limits.along(u)
    return Segment(kind, start_s, tuple(map(float, start_ned)), u, Profile1D(rest_to_rest(length_m, v, a, j)))


def descent_segment(
    start_ned: Vec3, start_s: float, limits: MotionLimits, land_speed_mps: float, slow_down_m: float
) -> Segment:
    """Landing descent from rest: down at ``limits.speed_down_mps`` while above the local down
    coordinate ``slow_down_m``, slowing so that it reaches ``land_speed_mps`` there, then a crawl at
    land speed that never ends (the land detector ends it)."""
    down: Vec3 = (0.0, 0.0, 1.0)
    _, a, j = limits.along(down)
    fast_mps = limits.speed_down_mps
    crawl = velocity_change(0.0, 0.0, land_speed_mps, a, j)
    phases = crawl
    if fast_mps > land_speed_mps:
        up_phases = velocity_change(0.0, 0.0, fast_mps, a, j)
        slow_phases = velocity_change(fast_mps, 0.0, land_speed_mps, a, j)
        ramps_m = Profile1D(up_phases).end_s_m + Profile1D(slow_phases, fast_mps).end_s_m
        fast_m = (slow_down_m - start_ned[2]) - ramps_m
        if fast_m >= 0.0:
            phases = [*up_phases, (fast_m / fast_mps, 0.0), *slow_phases]
    return Segment(SegmentKind.DESCENT, start_s, tuple(map(float, start_ned)), down, Profile1D(phases))


def brake_segment(
    pos_ned: Vec3, vel_ned: Vec3, acc_ned: Vec3, start_s: float, limits: MotionLimits
) -> Segment:
    """Bring a reference moving along a straight line (velocity and acceleration parallel) to rest."""
    speed = math.sqrt(vel_ned[0] ** 2 + vel_ned[1] ** 2 + vel_ned[2] ** 2)
    if speed < 1e-6:
        acc = math.sqrt(acc_ned[0] ** 2 + acc_ned[1] ** 2 + acc_ned[2] ** 2)
        if acc < 1e-6:
            return hold_segment(pos_ned, start_s)
        u = (acc_ned[0] / acc, acc_ned[1] / acc, acc_ned[2] / acc)
    else:
        u = (vel_ned[0] / speed, vel_ned[1] / speed, vel_ned[2] / speed)
    a0 = acc_ned[0] * u[0] + acc_ned[1] * u[1] + acc_ned[2] * u[2]
    _, a, j = limits.along(u)
    return Segment(
        SegmentKind.BRAKE, start_s, pos_ned, u, Profile1D(velocity_change(speed, a0, 0.0, a, j), speed, a0)
    )


class ReferenceQueue:
    """Segments in time order; the active one is the last that has started.

    Between the end of one segment and the start of the next the reference rests where the first
    ended. ``yaw_rad`` is the heading reference (held constant).
    """

    def __init__(self, pos_ned: Vec3 = _ZERO, start_s: float = 0.0, yaw_rad: float = 0.0) -> None:
        self.segments: list[Segment] = [hold_segment(pos_ned, start_s)]
        self.yaw_rad = yaw_rad

    def reset_hold(self, pos_ned: Vec3, t_s: float) -> None:
        """Drop everything and hold ``pos_ned`` from ``t_s``."""
        self.restart(hold_segment(pos_ned, t_s))

    def restart(self, segment: Segment) -> None:
        """Drop everything and follow ``segment``."""
        self.segments = [segment]

    def extend(self, segments: list[Segment]) -> None:
        """Append segments (each must start no earlier than the one before)."""
        self.segments.extend(segments)

    def drop_from(self, segment: Segment) -> None:
        """Drop ``segment`` and every segment after it."""
        del self.segments[self.segments.index(segment) :]

    def _index(self, t_s: float) -> int:
        segs = self.segments
        i = 0
        while i + 1 < len(segs) and segs[i + 1].start_s <= t_s:
            i += 1
        return i

    def active(self, t_s: float) -> Segment:
        """The segment that gives the reference at ``t_s``."""
        return self.segments[self._index(t_s)]

    @property
    def last(self) -> Segment:
        """The final queued segment."""
        return self.segments[-1]

    def sample(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        """(position m, velocity m/s, acceleration m/s²) NED at ``t_s``."""
        return self.active(t_s).sample(t_s)

    def prune(self, t_s: float) -> None:
        """Forget segments that can no longer be active at ``t_s`` or later."""
        i = self._index(t_s)
        if i:
            del self.segments[:i]

    def brake(self, t_s: float, limits: MotionLimits) -> Segment:
        """Replace the queue by a brake from the reference at ``t_s``; return it (plan on from its end)."""
        seg = brake_segment(*self.sample(t_s), t_s, limits)
        self.restart(seg)
        return seg

    def sample_horizon(self, time_us: int, dt_s: float, n: int) -> ReferenceHorizon:
        """The reference at ``time_us`` + k·``dt_s`` for k = 0…n (rows beyond a corner follow the queue)."""
        segs = self.segments
        t0_s = time_us * 1e-6
        i = self._index(t0_s)
        rows = []  # (pos, vel, acc) per k, as plain tuples: one array each at the end
        for k in range(n + 1):
            t_s = t0_s + k * dt_s
            while i + 1 < len(segs) and segs[i + 1].start_s <= t_s:
                i += 1
            rows.append(segs[i].sample(t_s))
        pos, vel, acc = (np.array(column, dtype=float) for column in zip(*rows, strict=True))
        return ReferenceHorizon(time_us, dt_s, pos, vel, acc, np.full(n + 1, self.yaw_rad))
