"""Offboard setpoints (SET_POSITION_TARGET_*, already in the local frame) and the reference they give.

A setpoint fixes some axes in position, some in velocity, and optionally the heading or its rate;
``None`` marks what it leaves free. The commander follows the newest one in OFFBOARD:

- **position only, all three axes**: a jump of more than :data:`STEP_MAX_M` from the reference is
  flown as a jerk-limited goto within the vehicle's speed limits (as DO_REPOSITION); a smaller one is
  taken as a step, so that a stream of nearby positions is tracked without stopping at each (a far
  target that moves more than that during each goto is flown stop and go);
- **anything else** (velocities, or positions on some axes only): from now on the reference moves at
  the given velocity (limited to the auto speeds) from the given position, or, on an axis given in
  velocity only, from where the vehicle is; an axis given neither way keeps the reference's position;
- **a heading alone** turns the vehicle on the path in force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.navigation.reference import (
    MotionLimits,
    ReferenceQueue,
    Segment,
    SegmentKind,
    leg_segment,
)
from autopilot.navigation.scurve import Profile1D
from flightkit.frames import Vec3

STEP_MAX_M = 1.0
"""A position-only setpoint at most this far from the reference is a step; farther, a goto (m)."""
CLIMB_MIN_M = 0.5
"""On the ground, a position setpoint at least this high above home starts a climb to it (m)."""

Axes = tuple[float | None, float | None, float | None]


@dataclass(frozen=True)
class OffboardSetpoint:
    """One setpoint in NED around home; ``None`` where the sender left the value free."""

    pos_ned_m: Axes = (None, None, None)
    vel_ned_mps: Axes = (None, None, None)
    yaw_rad: float | None = None
    yaw_rate_rps: float | None = None

    @property
    def moves(self) -> bool:
        """True if it sets a position or a velocity on some axis (a heading alone moves nothing)."""
        return any(v is not None for v in (*self.pos_ned_m, *self.vel_ned_mps))

    @property
    def empty(self) -> bool:
        """True if it sets nothing: no position, velocity, heading or heading rate."""
        return not self.moves and self.yaw_rad is None and self.yaw_rate_rps is None

    @property
    def motion(self) -> tuple[Axes, Axes]:
        """(positions, velocities): what moves the vehicle (two setpoints differing only in heading
        fly the same path)."""
        return self.pos_ned_m, self.vel_ned_mps

    @property
    def extrapolated(self) -> bool:
        """True if some axis has both a position and a velocity: the reference moves on from the
        position, so each new message restarts it there."""
        pairs = zip(self.pos_ned_m, self.vel_ned_mps, strict=True)
        return any(p is not None and v is not None for p, v in pairs)

    @property
    def position_only(self) -> bool:
        """All three positions and no velocity."""
        return None not in self.pos_ned_m and all(v is None for v in self.vel_ned_mps)

    def climb_height_m(self, home_down_m: float) -> float | None:
        """Height above home (local down ``home_down_m``) to climb to from the ground (position
        setpoints at least :data:`CLIMB_MIN_M` up), else None."""
        z = self.pos_ned_m[2]
        return home_down_m - z if z is not None and home_down_m - z >= CLIMB_MIN_M else None


def is_jump(sp: OffboardSetpoint, reference_ned: Vec3) -> bool:
    """True for a position-only setpoint farther than :data:`STEP_MAX_M` from the reference: flown as
    a goto."""
    return sp.position_only and math.dist(sp.pos_ned_m, reference_ned) > STEP_MAX_M  # type: ignore[arg-type]


def limited(vel_ned_mps: Vec3, limits: MotionLimits) -> Vec3:
    """``vel_ned_mps`` scaled down, if needed, to the horizontal and the climb or descent speed limit."""
    vn, ve, vd = vel_ned_mps
    scale = 1.0
    horizontal = math.hypot(vn, ve)
    if horizontal > limits.speed_xy_mps:
        scale = limits.speed_xy_mps / horizontal
    vertical_limit = limits.speed_up_mps if vd < 0.0 else limits.speed_down_mps
    if abs(vd) > vertical_limit:
        scale = min(scale, vertical_limit / abs(vd))
    return (vn * scale, ve * scale, vd * scale)


def segment(
    sp: OffboardSetpoint, reference_ned: Vec3, estimate_ned: Vec3, start_s: float, limits: MotionLimits
) -> Segment:
    """The reference that follows ``sp`` from ``start_s`` (not a jump), given where the reference and
    the estimate are (NED m); see the module docstring."""
    origin = tuple(
        p if p is not None else (e if v is not None else r)
        for p, v, e, r in zip(sp.pos_ned_m, sp.vel_ned_mps, estimate_ned, reference_ned, strict=True)
    )
    vel = limited(tuple(v if v is not None else 0.0 for v in sp.vel_ned_mps), limits)  # type: ignore[arg-type]
    speed_mps = math.sqrt(sum(v * v for v in vel))
    direction = tuple(v / speed_mps for v in vel) if speed_mps > 0.0 else (0.0, 0.0, 0.0)
    return Segment(SegmentKind.SETPOINT, start_s, origin, direction, Profile1D([], speed_mps))  # type: ignore[arg-type]


class OffboardFollower:
    """What OFFBOARD makes of a setpoint stream in the air: the newest setpoint, the one in force, and
    the goto flying to it. The commander owns the reference queue and decides when to follow."""

    def __init__(self) -> None:
        self.newest: OffboardSetpoint | None = None
        self.followed: OffboardSetpoint | None = None
        """The setpoint in force (None: none yet, or forgotten)."""
        self.climb_launched = False
        """A climb from the ground was started for :attr:`followed`: follow it from the top."""
        self._received = 0
        self._followed_at = 0
        self._goto: Segment | None = None

    def receive(self, sp: OffboardSetpoint) -> None:
        """A setpoint arrived."""
        self.newest = sp
        self._received += 1

    def forget(self) -> None:
        """Follow nothing (left OFFBOARD, disarmed, stream lost): the next setpoint is planned anew."""
        self.followed = self._goto = None
        self.climb_launched = False

    def mark_followed(self) -> None:
        """Count the newest setpoint as in force: planned by :meth:`update`, or planned otherwise (a
        NAV_TAKEOFF or a climb from the ground: the same setpoint sent again must not undo or repeat it)."""
        self.followed, self._followed_at = self.newest, self._received

    def update(
        self, queue: ReferenceQueue, t_s: float, estimate_ned: Vec3, limits: MotionLimits, dt_s: float
    ) -> bool:
        """Follow the newest setpoint in the air from ``t_s`` (see the module docstring); True if it
        was the first one followed since :meth:`forget`."""
        sp = self.newest
        assert sp is not None
        if sp.yaw_rad is not None:
            queue.yaw_rad = sp.yaw_rad
        elif sp.yaw_rate_rps is not None:
            queue.yaw_rad = math.remainder(queue.yaw_rad + sp.yaw_rate_rps * dt_s, math.tau)
        first = self.followed is None
        if not sp.moves:  # a heading alone: the path in force goes on
            self.mark_followed()
            return first
        same_path = not first and sp.motion == self.followed.motion  # type: ignore[union-attr]
        if same_path and not (sp.extrapolated and self._followed_at != self._received):
            return False
        goto = self._goto
        if (
            sp.position_only and goto is not None and goto in queue.segments and t_s < goto.end_s
            and math.dist(sp.pos_ned_m, goto.end_ned) <= STEP_MAX_M  # type: ignore[arg-type]
        ):
            return False  # the goto under way ends near enough: take the change when it arrives
        reference = queue.sample(t_s)[0]
        if is_jump(sp, reference):
            goal: Vec3 = sp.pos_ned_m  # type: ignore[assignment]
            stop = queue.brake(t_s, limits)
            self._goto = leg_segment(stop.end_ned, goal, stop.end_s, limits)
            queue.extend([self._goto])
        else:
            queue.restart(segment(sp, reference, estimate_ned, t_s, limits))
            self._goto = None
        self.mark_followed()
        return first
