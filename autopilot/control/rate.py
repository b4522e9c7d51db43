"""Body-rate PID → torque (PX4 ``RateControl`` structure, gains in physical units).

Per axis: angular-acceleration command ``α = P·e + I − D·ω̇`` with ``e = ω_sp − ω``, D acting on the
measured rate's derivative (low-passed at ``IMU_DGYRO_CUTOFF``, as PX4 does). The torque is the nominal
inertia times that command plus the gyroscopic term, ``τ = J α + ω × Jω`` (N m, body FRD), so the
gains mean the same on any airframe. Unlike PX4, whose gains act on a normalised torque, P is in
(rad/s²)/(rad/s), I in (rad/s²)/rad and the integrator limit in rad/s².

Anti-windup as PX4: the integrator stops growing in a direction the allocator reports saturated
(:meth:`RateController.set_saturation`), is shrunk for large errors (``i_factor``), is clamped to its
limit and is frozen while ``integrate`` is False (on the ground). Runs at 250 Hz on plain floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.paramspec import param
from autopilot.topics import EstimatedState, RateThrustSetpoint, TorqueThrustSetpoint
from flightkit.airframe import Airframe, load_airframe

RATE_LOOP_HZ = 250.0
"""The rate the attitude and rate controllers run at."""

_I_FACTOR_RATE_RPS = math.radians(400.0)


@dataclass
class RateConfig:
    """Rate PID gains (PX4 names; physical units, tuned for the paper's inertia and motor lag)."""

    roll_p: float = param("MC_ROLLRATE_P", 30.0, 0.0, 200.0, "1/s", "Roll rate error to angular accel gain")
    roll_i: float = param("MC_ROLLRATE_I", 15.0, 0.0, 200.0, "1/s^2", "Roll rate error integral gain")
    roll_d: float = param("MC_ROLLRATE_D", 0.2, 0.0, 2.0, "", "Roll angular accel damping gain")
    pitch_p: float = param(
        "MC_PITCHRATE_P", 30.0, 0.0, 200.0, "1/s", "Pitch rate error to angular accel gain"
    )
    pitch_i: float = param("MC_PITCHRATE_I", 15.0, 0.0, 200.0, "1/s^2", "Pitch rate error integral gain")
    pitch_d: float = param("MC_PITCHRATE_D", 0.2, 0.0, 2.0, "", "Pitch angular accel damping gain")
    yaw_p: float = param("MC_YAWRATE_P", 10.0, 0.0, 200.0, "1/s", "Yaw rate error to angular accel gain")
    yaw_i: float = param("MC_YAWRATE_I", 5.0, 0.0, 200.0, "1/s^2", "Yaw rate error integral gain")
    yaw_d: float = param("MC_YAWRATE_D", 0.0, 0.0, 2.0, "", "Yaw angular accel damping gain")
    roll_int_lim: float = param("MC_RR_INT_LIM", 10.0, 0.0, 100.0, "rad/s^2", "Roll rate integrator limit")
    pitch_int_lim: float = param("MC_PR_INT_LIM", 10.0, 0.0, 100.0, "rad/s^2", "Pitch rate integrator limit")
    yaw_int_lim: float = param("MC_YR_INT_LIM", 5.0, 0.0, 100.0, "rad/s^2", "Yaw rate integrator limit")
    dgyro_cutoff_hz: float = param(
        "IMU_DGYRO_CUTOFF",
        30.0,
        1.0,
        120.0,
        "Hz",
        "Low-pass cutoff of the rate derivative used by the D term",
    )


class RateController:
    """Rate setpoint + estimated body rates → torque (N m, FRD) and collective thrust."""

    def __init__(self, config: RateConfig | None = None, airframe: Airframe | None = None) -> None:
        self.config = c = config or RateConfig()
        af = airframe or load_airframe()
        self._j = (af.inertia_xx_kgm2, af.inertia_yy_kgm2, af.inertia_zz_kgm2)
        self._kp = (c.roll_p, c.pitch_p, c.yaw_p)
        self._ki = (c.roll_i, c.pitch_i, c.yaw_i)
        self._kd = (c.roll_d, c.pitch_d, c.yaw_d)
        self._int_lim = (c.roll_int_lim, c.pitch_int_lim, c.yaw_int_lim)
        self._tau_d_s = 1.0 / (2.0 * math.pi * c.dgyro_cutoff_hz)
        self._sat_pos = [False, False, False]
        self._sat_neg = [False, False, False]
        self._last_thrust_n = 0.0
        self.last_update_valid = True
        self.reset()

    @property
    def integrator_rps2(self) -> tuple[float, float, float]:
        """The integral parts of the angular-acceleration command (rad/s², FRD)."""
        return self._int[0], self._int[1], self._int[2]

    def reset(self) -> None:
        """Zero the integrators and the derivative filter (e.g. at arming)."""
        self._int = [0.0, 0.0, 0.0]
        self._rate_prev: tuple[float, float, float] | None = None
        self._rate_dot = [0.0, 0.0, 0.0]
        self._last_time_us: int | None = None

    def set_saturation(self, positive: Sequence[bool], negative: Sequence[bool]) -> None:
        """Per-axis saturation reported by the allocator (roll, pitch, yaw); used by the next update."""
        self._sat_pos = [bool(v) for v in positive[:3]]
        self._sat_neg = [bool(v) for v in negative[:3]]

    def update(
        self, state: EstimatedState, setpoint: RateThrustSetpoint, integrate: bool = True
    ) -> TorqueThrustSetpoint:
        """One 250 Hz step; ``integrate=False`` freezes the integrators (landed)."""
        thrust_n = float(setpoint.thrust_n)
        if math.isfinite(thrust_n):
            self._last_thrust_n = max(thrust_n, 0.0)
        wx, wy, wz = np.asarray(state.rates_frd_rps, dtype=float).tolist()[:3]
        spx, spy, spz = np.asarray(setpoint.rates_frd_rps, dtype=float).tolist()[:3]
        w, sp = (wx, wy, wz), (spx, spy, spz)
        w_ok = math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)
        sp_ok = math.isfinite(spx) and math.isfinite(spy) and math.isfinite(spz)
        self.last_update_valid = w_ok and sp_ok and math.isfinite(thrust_n)
        if not w_ok:
            self._rate_prev = None
            return TorqueThrustSetpoint(state.time_us, np.zeros(3), self._last_thrust_n)
        if not sp_ok:
            sp = (0.0, 0.0, 0.0)
        dt_s = self._step_dt(state.time_us)
        self._update_rate_dot(w, dt_s)

        jx, jy, jz = self._j
        acc = [0.0, 0.0, 0.0]
        for i in range(3):
            err = sp[i] - w[i]
            acc[i] = self._kp[i] * err + self._int[i] - self._kd[i] * self._rate_dot[i]
            if integrate:
                self._integrate(i, err, dt_s)
        # τ = J α + ω × (J ω)
        hx, hy, hz = jx * w[0], jy * w[1], jz * w[2]
        torque = np.array(
            [
                jx * acc[0] + w[1] * hz - w[2] * hy,
                jy * acc[1] + w[2] * hx - w[0] * hz,
                jz * acc[2] + w[0] * hy - w[1] * hx,
            ]
        )
        return TorqueThrustSetpoint(state.time_us, torque, self._last_thrust_n)

    def _step_dt(self, time_us: int) -> float:
        last, self._last_time_us = self._last_time_us, time_us
        nominal = 1.0 / RATE_LOOP_HZ
        if last is None:
            return nominal
        dt_s = (time_us - last) * 1e-6
        return dt_s if 0.0005 <= dt_s <= 0.02 else nominal

    def _update_rate_dot(self, w: tuple[float, float, float], dt_s: float) -> None:
        prev, self._rate_prev = self._rate_prev, w
        if prev is None:
            return
        alpha = dt_s / (dt_s + self._tau_d_s)
        for i in range(3):
            raw = (w[i] - prev[i]) / dt_s
            self._rate_dot[i] += alpha * (raw - self._rate_dot[i])

    def _integrate(self, i: int, err: float, dt_s: float) -> None:
        if self._sat_pos[i]:
            err = min(err, 0.0)
        if self._sat_neg[i]:
            err = max(err, 0.0)
        i_factor = max(0.0, 1.0 - (err / _I_FACTOR_RATE_RPS) ** 2)
        value = self._int[i] + i_factor * self._ki[i] * err * dt_s
        lim = self._int_lim[i]
        self._int[i] = min(max(value, -lim), lim)
