"""Desired acceleration + yaw → attitude and collective thrust (the paper's eq 17–18, done as PX4 does).

The thrust force needed for a NED acceleration ``a`` is ``F = m (a − g e_z)``; the body z axis (FRD, down)
points along ``−F``, i.e. along ``−(a − g)`` (PX4 ``bodyzToAttitude``), and the yaw reference fixes the
rotation about it. The paper writes the same thing as roll/pitch angles from the acceleration and yaw
(eq 17–18); the thrust vector form needs no small-angle assumption and works at any yaw.

Limits, in PX4's priority order: the upward (vertical) thrust is kept within [min, max] thrust while a
horizontal margin is reserved; then the horizontal thrust is cut to the tilt limit and to what the
remaining thrust allows. The acceleration the limited setpoint really produces is reported back
(``acc_cmd_ned_mps2``) for anti-windup and bumpless switching.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.paramspec import param
from autopilot.topics import AttitudeThrustSetpoint
from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, quat_from_rotmat


@dataclass
class ThrustVectorConfig:
    """Thrust and tilt limits shared by both position controllers (PX4 names and meaning)."""

    tilt_max_deg: float = param(
        "MPC_TILTMAX_AIR", 35.0, 5.0, 80.0, "deg", "Maximum tilt of the thrust vector from vertical in flight"
    )
    thr_min: float = param(
        "MPC_THR_MIN", 0.05, 0.01, 0.5, "norm", "Minimum collective thrust, fraction of the maximum thrust"
    )
    thr_max: float = param(
        "MPC_THR_MAX", 1.0, 0.3, 1.0, "norm", "Maximum collective thrust, fraction of the maximum thrust"
    )
    thr_xy_margin: float = param(
        "MPC_THR_XY_MARG",
        0.3,
        0.0,
        0.5,
        "norm",
        "Horizontal thrust kept available when the vertical demand saturates, fraction of maximum thrust",
    )


@dataclass(frozen=True)
class AccelerationLimits:
    """Per-axis bounds on the commanded NED acceleration (m/s²), for the MPC's box constraints.

    Each bound is reachable on its own, and full horizontal acceleration is reachable together with
    any climb up to ``up_max_mps2``; descending faster than hover leaves less thrust to tilt, which the
    thrust vector resolves with vertical priority (the MPC sees the produced acceleration next step).
    """

    horizontal_mps2: float  # per-axis bound, g·tan(tilt_max) (tilt limit at hover thrust)
    down_max_mps2: float  # largest +z (downward) acceleration, from the minimum thrust
    up_max_mps2: float  # largest upward acceleration (positive number), from max thrust at full tilt


class ThrustVector:
    """Maps a desired NED acceleration and yaw to an :class:`AttitudeThrustSetpoint`, within the limits."""

    def __init__(self, config: ThrustVectorConfig, airframe: Airframe) -> None:
        self.mass_kg = airframe.mass_kg
        self.thrust_max_n = config.thr_max * airframe.max_thrust_n
        self.thrust_min_n = config.thr_min * airframe.max_thrust_n
        self.margin_n = config.thr_xy_margin * airframe.max_thrust_n
        self.tilt_max_rad = math.radians(config.tilt_max_deg)
        self._tan_tilt = math.tan(self.tilt_max_rad)
        self.hover_thrust_n = airframe.mass_kg * GRAVITY_MPS2

    def limits(self) -> AccelerationLimits:
        """The per-axis acceleration bounds implied by the tilt and thrust limits."""
        g, m = GRAVITY_MPS2, self.mass_kg
        up_thrust_at_tilt_n = math.sqrt(max(self.thrust_max_n**2 - self.margin_n**2, 0.0))
        up_thrust_at_tilt_n = min(up_thrust_at_tilt_n, self.thrust_max_n * math.cos(self.tilt_max_rad))
        return AccelerationLimits(
            horizontal_mps2=g * self._tan_tilt,
            down_max_mps2=g - self.thrust_min_n / m,
            up_max_mps2=up_thrust_at_tilt_n / m - g,
        )

    def setpoint(
        self, time_us: int, ax: float, ay: float, az: float, yaw_rad: float
    ) -> AttitudeThrustSetpoint:
        """The attitude/thrust setpoint for acceleration (ax, ay, az) NED m/s² and heading ``yaw_rad``.

        Non-finite inputs must be filtered by the caller; the output is always finite.
        """
        m = self.mass_kg
        thr_max = self.thrust_max_n
        # Upward thrust component needed, and the horizontal thrust asked for (N).
        fz_up = m * (GRAVITY_MPS2 - az)
        fx, fy = m * ax, m * ay
        fh = math.hypot(fx, fy)
        # Vertical priority with a horizontal margin (PX4 MPC_THR_XY_MARG).
        fz_up_max = math.sqrt(max(thr_max * thr_max - min(fh, self.margin_n) ** 2, 0.0))
        fz_up = min(max(fz_up, self.thrust_min_n), fz_up_max)
        # Horizontal: tilt limit, then what the remaining thrust allows.
        fh_max = min(fz_up * self._tan_tilt, math.sqrt(max(thr_max * thr_max - fz_up * fz_up, 0.0)))
        if fh > fh_max:
            scale = fh_max / fh
            fx, fy, fh = fx * scale, fy * scale, fh_max
        thrust_n = math.sqrt(fz_up * fz_up + fh * fh)
        if thrust_n < self.thrust_min_n:  # only when fz_up hit the floor and fh is 0: stay level
            thrust_n = self.thrust_min_n
        # Body z (FRD down) = -F/|F| with F = (fx, fy, -fz_up) in NED.
        zx, zy, zz = -fx / thrust_n, -fy / thrust_n, fz_up / thrust_n
        quat = _body_z_to_quat(zx, zy, zz, yaw_rad)
        acc = np.array([fx / m, fy / m, GRAVITY_MPS2 - fz_up / m])
        return AttitudeThrustSetpoint(
            time_us=time_us, quat_wxyz=quat, thrust_n=thrust_n, acc_cmd_ned_mps2=acc
        )


def _body_z_to_quat(zx: float, zy: float, zz: float, yaw_rad: float) -> np.ndarray:
    """Attitude whose body z axis is the unit vector (zx, zy, zz) NED and whose heading is ``yaw_rad``.

    PX4 ``bodyzToAttitude``: body x = y_C × z with y_C = (−sin ψ, cos ψ, 0); body y = z × x. ``zz`` is
    always > 0 here (upward thrust is at least the minimum thrust).
    """
    s, c = math.sin(yaw_rad), math.cos(yaw_rad)
    xx, xy, xz = c * zz, s * zz, -s * zy - c * zx
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / n, xy / n, xz / n
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    rot = np.array([[xx, yx, zx], [xy, yy, zy], [xz, yz, zz]])
    return quat_from_rotmat(rot)
