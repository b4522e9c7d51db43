"""PX4's quaternion attitude P controller (``AttitudeControl``): attitude setpoint → body-rate setpoint.

Roll/pitch (the thrust direction) have priority over yaw: the controller first turns the body z axis
onto the desired one along the shortest path, then blends in only ``MC_YAW_WEIGHT`` of the remaining
yaw error (the yaw gain is divided by the weight so it keeps its meaning). The error is the vector
part of the error quaternion (2 sin(α/2)·axis, body FRD) times the P gains; the resulting rates are
limited per axis. Runs at 250 Hz on plain floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.paramspec import param
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, RateThrustSetpoint
from flightkit.frames import Quat


@dataclass
class AttitudeConfig:
    """Attitude P gains and body-rate limits (PX4 names, units and defaults)."""

    roll_p: float = param("MC_ROLL_P", 6.5, 0.0, 12.0, "1/s", "Roll attitude error to roll rate gain")
    pitch_p: float = param("MC_PITCH_P", 6.5, 0.0, 12.0, "1/s", "Pitch attitude error to pitch rate gain")
    yaw_p: float = param("MC_YAW_P", 2.8, 0.0, 5.0, "1/s", "Yaw attitude error to yaw rate gain")
    yaw_weight: float = param(
        "MC_YAW_WEIGHT", 0.4, 0.0, 1.0, "", "Share of the yaw error corrected together with roll/pitch"
    )
    rollrate_max_dps: float = param(
        "MC_ROLLRATE_MAX", 220.0, 0.0, 1800.0, "deg/s", "Maximum roll rate setpoint"
    )
    pitchrate_max_dps: float = param(
        "MC_PITCHRATE_MAX", 220.0, 0.0, 1800.0, "deg/s", "Maximum pitch rate setpoint"
    )
    yawrate_max_dps: float = param("MC_YAWRATE_MAX", 200.0, 0.0, 1800.0, "deg/s", "Maximum yaw rate setpoint")


def _mul(p: Quat, q: Quat) -> Quat:
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def _inv(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def _dcm_z(q: Quat) -> tuple[float, float, float]:
    """Third column of R(q): the body z axis in NED."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def _normalized(q: Quat) -> Quat | None:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not math.isfinite(n) or n < 1e-6:
        return None
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _shortest_rotation(src: tuple[float, float, float], dst: tuple[float, float, float]) -> Quat:
    """Shortest rotation taking unit vector ``src`` onto ``dst`` (PX4 ``Quaternion(src, dst)``)."""
    cx = src[1] * dst[2] - src[2] * dst[1]
    cy = src[2] * dst[0] - src[0] * dst[2]
    cz = src[0] * dst[1] - src[1] * dst[0]
    dot = src[0] * dst[0] + src[1] * dst[1] + src[2] * dst[2]
    if math.sqrt(cx * cx + cy * cy + cz * cz) < 1e-5 and dot < 0.0:
        # Opposite vectors: rotate by π about an axis orthogonal to src.
        ax, ay, az = abs(src[0]), abs(src[1]), abs(src[2])
        other = (1.0, 0.0, 0.0) if ax <= ay and ax <= az else (0.0, 1.0, 0.0) if ay <= az else (0.0, 0.0, 1.0)
        cx = src[1] * other[2] - src[2] * other[1]
        cy = src[2] * other[0] - src[0] * other[2]
        cz = src[0] * other[1] - src[1] * other[0]
        w = 0.0
    else:
        w = dot + 1.0
    q = _normalized((w, cx, cy, cz))
    return q if q is not None else (1.0, 0.0, 0.0, 0.0)


class AttitudeController:
    """Attitude setpoint + estimated attitude → body-rate setpoint (FRD, rad/s) and the same thrust."""

    def __init__(self, config: AttitudeConfig | None = None) -> None:
        self.config = config = config or AttitudeConfig()
        self._yaw_w = min(max(config.yaw_weight, 0.0), 1.0)
        yaw_gain = config.yaw_p / self._yaw_w if self._yaw_w > 1e-4 else config.yaw_p
        self._gain = (config.roll_p, config.pitch_p, yaw_gain)
        self._rate_max = (
            math.radians(config.rollrate_max_dps),
            math.radians(config.pitchrate_max_dps),
            math.radians(config.yawrate_max_dps),
        )
        self._last_thrust_n = 0.0
        self.last_update_valid = True

    def update(self, state: EstimatedState, setpoint: AttitudeThrustSetpoint) -> RateThrustSetpoint:
        """One 250 Hz step. Non-finite attitudes give a zero rate setpoint and ``last_update_valid`` False."""
        thrust_n = float(setpoint.thrust_n)
        if math.isfinite(thrust_n):
            self._last_thrust_n = max(thrust_n, 0.0)
        q = _normalized(tuple(np.asarray(state.quat_wxyz, dtype=float).tolist()))  # type: ignore[arg-type]
        qd = _normalized(tuple(np.asarray(setpoint.quat_wxyz, dtype=float).tolist()))  # type: ignore[arg-type]
        self.last_update_valid = q is not None and qd is not None and math.isfinite(thrust_n)
        if q is None or qd is None:
            return RateThrustSetpoint(state.time_us, np.zeros(3), self._last_thrust_n)
        rates = self.rates_for(q, qd)
        return RateThrustSetpoint(state.time_us, np.array(rates), self._last_thrust_n)

    def rates_for(self, q: Quat, qd: Quat) -> tuple[float, float, float]:
        """Body-rate setpoint (rad/s, FRD) for unit quaternions ``q`` (estimate) and ``qd`` (setpoint)."""
        # Reduced setpoint: only tilt the current body z onto the desired one (world-frame rotation).
        qd_red = _shortest_rotation(_dcm_z(q), _dcm_z(qd))
        if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
            qd_red = qd
        else:
            qd_red = _mul(qd_red, q)
        # Blend in a share of the remaining yaw rotation.
        q_mix = _mul(_inv(qd_red), qd)
        if q_mix[0] < 0.0:
            q_mix = (-q_mix[0], -q_mix[1], -q_mix[2], -q_mix[3])
        mw = min(max(q_mix[0], -1.0), 1.0)
        mz = min(max(q_mix[3], -1.0), 1.0)
        qd = _mul(
            qd_red, (math.cos(self._yaw_w * math.acos(mw)), 0.0, 0.0, math.sin(self._yaw_w * math.asin(mz)))
        )
        # Error quaternion q⁻¹ ⊗ qd; its vector part (canonical) is the attitude error.
        qe = _mul(_inv(q), qd)
        sign = 2.0 if qe[0] >= 0.0 else -2.0
        out = []
        for i in range(3):
            r = sign * qe[i + 1] * self._gain[i]
            lim = self._rate_max[i]
            out.append(min(max(r, -lim), lim))
        return out[0], out[1], out[2]
