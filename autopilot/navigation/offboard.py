"""Offboard setpoints (SET_POSITION_TARGET_*, already in the local frame) and the reference they give.

A setpoint fixes some axes in position, some in velocity, and optionally the heading or its rate;
``None`` marks what it leaves free. The commander follows the newest one in OFFBOARD:

- **position only, all three axes**: a jump of more than :data:`STEP_MAX_M` from the reference is
  flown as a jerk-limited goto within the vehicle's speed limits (as DO_REPOSITION); a smaller one is
  taken as a step, so that a stream of nearby positions is tracked without stopping at each;
- **anything else** (velocities, or positions on some axes only): from now on the reference moves at
  the given velocity from the given position, or, on an axis given in velocity only, from where the
  vehicle is; an axis given neither way keeps the reference's current position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.navigation.reference import Segment, SegmentKind, Vec3
from autopilot.navigation.scurve import Profile1D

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
    def position_only(self) -> bool:
        """All three positions and no velocity."""
        return None not in self.pos_ned_m and all(v is None for v in self.vel_ned_mps)

    def climb_height_m(self) -> float | None:
        """Height above home to climb to from the ground (position setpoints at least
        :data:`CLIMB_MIN_M` up), else None."""
        z = self.pos_ned_m[2]
        return -z if z is not None and -z >= CLIMB_MIN_M else None


def is_jump(sp: OffboardSetpoint, reference_ned: Vec3) -> bool:
    """True for a position-only setpoint farther than :data:`STEP_MAX_M` from the reference: flown as
    a goto."""
    return sp.position_only and math.dist(sp.pos_ned_m, reference_ned) > STEP_MAX_M  # type: ignore[arg-type]


def segment(sp: OffboardSetpoint, reference_ned: Vec3, estimate_ned: Vec3, start_s: float) -> Segment:
    """The reference that follows ``sp`` from ``start_s`` (not a jump), given where the reference and
    the estimate are (NED m); see the module docstring."""
    origin = tuple(
        p if p is not None else (e if v is not None else r)
        for p, v, e, r in zip(sp.pos_ned_m, sp.vel_ned_mps, estimate_ned, reference_ned, strict=True)
    )
    vel = tuple(v if v is not None else 0.0 for v in sp.vel_ned_mps)
    speed_mps = math.sqrt(sum(v * v for v in vel))
    direction = tuple(v / speed_mps for v in vel) if speed_mps > 0.0 else (0.0, 0.0, 0.0)
    return Segment(SegmentKind.SETPOINT, start_s, origin, direction, Profile1D([], speed_mps))  # type: ignore[arg-type]
