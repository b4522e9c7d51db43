"""PX4's multicopter position cascade: position P → velocity PID → acceleration → thrust vector.

Follows PX4 ``PositionControl``: the velocity setpoint is the reference velocity (feedforward) plus
``MPC_*_P`` times the position error, limited horizontally (the position part has priority) and
vertically (climb / descent limits); the acceleration setpoint is the reference acceleration
(feedforward) plus the velocity PID, whose D acts on the estimated acceleration. Anti-windup: the
vertical integrator stops while the thrust is saturated in the direction it pushes, the horizontal one
uses PX4's tracking anti-reset-windup, and both are bounded. NaN in a reference field means "not
controlled" (PX4 semantics): a NaN position drops that axis' P term, a NaN velocity or acceleration
feedforward counts as zero. A non-finite position or velocity estimate is rejected: the output is a
level, hover-thrust setpoint and ``last_update_valid`` is False.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.interface import ReferenceShape
from autopilot.control.thrust_vector import ThrustVector, ThrustVectorConfig
from autopilot.paramspec import param
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from flightkit.airframe import Airframe, load_airframe
from flightkit.frames import GRAVITY_MPS2, euler_from_quat

POSITION_RATE_HZ = 50.0
"""The fixed rate both position controllers run at."""

_DT_MIN_S, _DT_MAX_S = 0.002, 0.1


@dataclass
class PidPositionConfig:
    """Gains and limits of the PID cascade: PX4 names and units; gains tuned up from PX4's defaults for
    this airframe (docs/control.md, "Tuning the PID"), limits are PX4's defaults."""

    xy_p: float = param("MPC_XY_P", 1.5, 0.0, 5.0, "1/s", "Horizontal position error to velocity gain")
    xy_vel_p: float = param(
        "MPC_XY_VEL_P_ACC", 4.0, 0.1, 10.0, "1/s", "Horizontal velocity error to acceleration gain"
    )
    xy_vel_i: float = param(
        "MPC_XY_VEL_I_ACC", 2.0, 0.0, 10.0, "1/s^2", "Horizontal velocity error integral gain"
    )
    xy_vel_d: float = param(
        "MPC_XY_VEL_D_ACC", 0.3, 0.0, 2.0, "", "Horizontal velocity derivative gain (on estimated accel)"
    )
    z_p: float = param("MPC_Z_P", 1.5, 0.0, 5.0, "1/s", "Vertical position error to velocity gain")
    z_vel_p: float = param(
        "MPC_Z_VEL_P_ACC", 6.0, 0.1, 15.0, "1/s", "Vertical velocity error to acceleration gain"
    )
    z_vel_i: float = param(
        "MPC_Z_VEL_I_ACC", 3.0, 0.0, 10.0, "1/s^2", "Vertical velocity error integral gain"
    )
    z_vel_d: float = param(
        "MPC_Z_VEL_D_ACC", 0.0, 0.0, 2.0, "", "Vertical velocity derivative gain (on estimated accel)"
    )
    xy_vel_max_mps: float = param(
        "MPC_XY_VEL_MAX", 12.0, 0.5, 20.0, "m/s", "Maximum horizontal velocity setpoint"
    )
    z_vel_max_up_mps: float = param("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s", "Maximum climb rate setpoint")
    z_vel_max_dn_mps: float = param("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s", "Maximum descent rate setpoint")


def _finite3(v: np.ndarray) -> bool:
    return bool(np.isfinite(v).all())


def constrain_xy(v0: np.ndarray, v1: np.ndarray, max_norm: float) -> np.ndarray:
    """``v0 + v1`` limited to ``max_norm``, keeping as much of ``v0`` as possible (PX4 ``constrainXY``)."""
    total = v0 + v1
    if math.hypot(total[0], total[1]) <= max_norm:
        return total
    n0 = math.hypot(v0[0], v0[1])
    if n0 >= max_norm:
        return v0 * (max_norm / n0)
    n1 = math.hypot(v1[0], v1[1])
    if n0 < 1e-3:
        return v1 * (max_norm / n1)
    u1 = v1 / n1
    m = float(u1 @ v0)
    s = -m + math.sqrt(m * m - (float(v0 @ v0) - max_norm * max_norm))
    return v0 + u1 * s


class PidPositionController:
    """PX4-style PID position controller (implements :class:`PositionController`)."""

    def __init__(
        self,
        config: PidPositionConfig | None = None,
        thrust_config: ThrustVectorConfig | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        self.config = config = config or PidPositionConfig()
        self.thrust_vector = ThrustVector(thrust_config or ThrustVectorConfig(), airframe or load_airframe())
        self._kp_pos = np.array([config.xy_p, config.xy_p, config.z_p])
        self._kp_vel = np.array([config.xy_vel_p, config.xy_vel_p, config.z_vel_p])
        self._ki_vel = np.array([config.xy_vel_i, config.xy_vel_i, config.z_vel_i])
        self._kd_vel = np.array([config.xy_vel_d, config.xy_vel_d, config.z_vel_d])
        self._int_max_xy_mps2 = self.thrust_vector.limits().horizontal_mps2
        self._vel_int = np.zeros(3)  # integral part of the acceleration setpoint (m/s²)
        self._last_time_us: int | None = None
        self._bumpless_acc: np.ndarray | None = None
        self.last_update_valid = True

    @property
    def reference_shape(self) -> ReferenceShape:
        """The horizon it reads: row 0 only (the PX4 trajectory setpoint)."""
        return ReferenceShape(1.0 / POSITION_RATE_HZ, 0)

    @property
    def integrator_mps2(self) -> np.ndarray:
        """The velocity integrator (its contribution to the acceleration setpoint, NED m/s²)."""
        return self._vel_int.copy()

    def reset(self, state: EstimatedState, last: AttitudeThrustSetpoint | None) -> None:
        """Zero the integrator; with ``last``, the next output is made to continue from ``last``."""
        self._vel_int[:] = 0.0
        self._last_time_us = None
        acc = None if last is None else np.asarray(last.acc_cmd_ned_mps2, dtype=float)
        self._bumpless_acc = acc.copy() if acc is not None and _finite3(acc) else None

    def update(self, state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint:
        """One 50 Hz step: row 0 of ``ref`` is the PX4 trajectory setpoint (pos, vel, acc, yaw)."""
        pos, vel = state.pos_ned_m, state.vel_ned_mps
        if not (_finite3(pos) and _finite3(vel)):
            self.last_update_valid = False
            return hold_setpoint(state, self.thrust_vector)
        self.last_update_valid = True
        dt_s = self._step_dt(state.time_us)
        cfg = self.config

        pos_sp = ref.pos_ned_m[0]
        vel_ff = np.nan_to_num(ref.vel_ned_mps[0], nan=0.0, posinf=0.0, neginf=0.0)
        acc_ff = np.nan_to_num(ref.acc_ned_mps2[0], nan=0.0, posinf=0.0, neginf=0.0)

        # Position P: a NaN position setpoint leaves that axis to the velocity loop.
        vel_sp_pos = np.where(np.isfinite(pos_sp), (pos_sp - pos) * self._kp_pos, 0.0)
        vel_sp = np.empty(3)
        vel_sp[:2] = constrain_xy(vel_sp_pos[:2], vel_ff[:2], cfg.xy_vel_max_mps)
        vel_sp[2] = min(max(vel_sp_pos[2] + vel_ff[2], -cfg.z_vel_max_up_mps), cfg.z_vel_max_dn_mps)

        # Velocity PID with D on the estimated acceleration, plus the acceleration feedforward.
        vel_err = vel_sp - vel
        vel_dot = state.accel_ned_mps2 if _finite3(state.accel_ned_mps2) else np.zeros(3)
        acc_pd = acc_ff + self._kp_vel * vel_err - self._kd_vel * vel_dot
        if self._bumpless_acc is not None:
            self._vel_int = self._bumpless_acc - acc_pd
            self._bound_integrator()
            self._bumpless_acc = None
        acc_sp = acc_pd + self._vel_int

        yaw_sp = float(ref.yaw_rad[0])
        if not math.isfinite(yaw_sp):
            yaw_sp = heading_of(state)
        out = self.thrust_vector.setpoint(state.time_us, acc_sp[0], acc_sp[1], acc_sp[2], yaw_sp)
        self._integrate(vel_err, acc_sp, out.acc_cmd_ned_mps2, dt_s)
        return out

    def _step_dt(self, time_us: int) -> float:
        last, self._last_time_us = self._last_time_us, time_us
        if last is None:
            return 1.0 / POSITION_RATE_HZ
        dt_s = (time_us - last) * 1e-6
        return dt_s if _DT_MIN_S <= dt_s <= _DT_MAX_S else 1.0 / POSITION_RATE_HZ

    def _integrate(self, vel_err: np.ndarray, acc_sp: np.ndarray, acc_out: np.ndarray, dt_s: float) -> None:
        err = vel_err.copy()
        # Vertical: no integration while the thrust limit holds the output back in that direction.
        if (acc_out[2] < acc_sp[2] - 1e-6 and err[2] > 0.0) or (
            acc_out[2] > acc_sp[2] + 1e-6 and err[2] < 0.0
        ):
            err[2] = 0.0
        # Horizontal: PX4 tracking anti-reset-windup (Rundqwist 1990), active only when saturated.
        sp_xy, out_xy = acc_sp[:2], acc_out[:2]
        limited_xy = out_xy if float(sp_xy @ sp_xy) > float(out_xy @ out_xy) else sp_xy
        err[:2] -= (2.0 / self.config.xy_vel_p) * (sp_xy - limited_xy)
        self._vel_int += err * self._ki_vel * dt_s
        self._bound_integrator()

    def _bound_integrator(self) -> None:
        self._vel_int[2] = min(max(self._vel_int[2], -GRAVITY_MPS2), GRAVITY_MPS2)
        n_xy = math.hypot(self._vel_int[0], self._vel_int[1])
        if n_xy > self._int_max_xy_mps2:
            self._vel_int[:2] *= self._int_max_xy_mps2 / n_xy


def heading_of(state: EstimatedState) -> float:
    """Heading of the estimate (rad), 0 if its attitude is not finite."""
    q = state.quat_wxyz
    if not np.isfinite(q).all() or float(q @ q) < 1e-6:
        return 0.0
    return euler_from_quat(q / math.sqrt(float(q @ q)))[2]


def hold_setpoint(state: EstimatedState, thrust_vector: ThrustVector) -> AttitudeThrustSetpoint:
    """The safe output for a rejected estimate: level at the current heading, hover thrust."""
    return thrust_vector.setpoint(state.time_us, 0.0, 0.0, 0.0, heading_of(state))
