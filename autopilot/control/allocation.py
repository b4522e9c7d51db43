"""Control allocation: collective thrust + body torques → normalised motor commands (inverse of eq 10).

Eq (10), "+" frame, motors 1 front, 2 right, 3 back, 4 left, ``s_i = ω_i²``::

    u1 = b (s1 + s2 + s3 + s4)        thrust (N)
    u2 = l b (s4 − s2)                roll torque (N m)
    u3 = l b (s1 − s3)                pitch torque (N m)
    u4 = d (−s1 + s2 − s3 + s4)       yaw torque (N m)

Inverted with the nominal airframe and normalised by ``ω_max²``, each motor is
``s_i = t + rp_i + y_i`` with a common thrust part ``t``, a roll/pitch part ``rp`` and a yaw part ``y``.
Desaturation (airmode-like, one pass, no iteration): roll/pitch are kept whole if their spread fits in
the command range, by moving the collective thrust as little as needed (roll/pitch beat thrust at the
limits); only if even the spread does not fit are roll and pitch scaled down together. Yaw is given up
first: it is scaled by the largest factor in [0, 1] that keeps every motor in range, thrust untouched.
The command is ``c_i = sqrt(s_i)`` (i.e. ω_i/ω_max) in [``MOT_CMD_MIN``, ``MOT_CMD_MAX``]. Non-finite
inputs never reach the motors: a NaN torque axis counts as zero, a NaN thrust gives idle on all motors,
and ``nan_input`` is set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.paramspec import param
from autopilot.topics import TorqueThrustSetpoint
from flightkit.airframe import Airframe, load_airframe
from flightkit.mixer import wrench_from_commands as wrench_from_commands  # eq (10) forward, re-exported


@dataclass
class AllocationConfig:
    """Motor command range used by the allocator."""

    cmd_min: float = param(
        "MOT_CMD_MIN",
        0.05,
        0.0,
        0.3,
        "norm",
        "Lowest motor command in flight (idle), fraction of max rotor speed",
    )
    cmd_max: float = param(
        "MOT_CMD_MAX", 1.0, 0.5, 1.0, "norm", "Highest motor command, fraction of max rotor speed"
    )


@dataclass
class AllocationResult:
    """Motor commands and what had to be given up to produce them."""

    commands: np.ndarray  # (4,) normalised, motors 1..4, in [cmd_min, cmd_max]
    saturation_positive: tuple[bool, bool, bool]  # roll, pitch, yaw demand cut while positive
    saturation_negative: tuple[bool, bool, bool]  # roll, pitch, yaw demand cut while negative
    thrust_changed: bool  # the collective thrust was moved to keep roll/pitch
    nan_input: bool  # a non-finite input was replaced


class ControlAllocator:
    """Thrust + torques (N, N m, FRD) → normalised motor commands for the nominal "+" airframe."""

    def __init__(self, config: AllocationConfig | None = None, airframe: Airframe | None = None) -> None:
        self.config = c = config or AllocationConfig()
        self.airframe = af = airframe or load_airframe()
        w2max = af.rotor_speed_max_radps**2
        self._k_thrust = 1.0 / (4.0 * af.thrust_coeff_n_s2 * w2max)
        self._k_rp = 1.0 / (2.0 * af.arm_length_m * af.thrust_coeff_n_s2 * w2max)
        self._k_yaw = 1.0 / (4.0 * af.drag_torque_coeff_nm_s2 * w2max)
        self._s_min = c.cmd_min * c.cmd_min
        self._s_max = c.cmd_max * c.cmd_max

    def allocate(self, setpoint: TorqueThrustSetpoint) -> AllocationResult:
        """Motor commands for ``setpoint``; never NaN."""
        thrust_n = float(setpoint.thrust_n)
        tq = np.asarray(setpoint.torque_frd_nm, dtype=float).tolist()[:3]
        nan_input = not (
            math.isfinite(thrust_n) and math.isfinite(tq[0]) and math.isfinite(tq[1]) and math.isfinite(tq[2])
        )
        if not math.isfinite(thrust_n):
            idle = np.full(4, self.config.cmd_min)
            return AllocationResult(idle, (False,) * 3, (False,) * 3, False, True)
        tq = [v if math.isfinite(v) else 0.0 for v in tq]
        s_min, s_max = self._s_min, self._s_max
        width = s_max - s_min

        t = max(thrust_n, 0.0) * self._k_thrust
        r = tq[0] * self._k_rp  # motor 4 +r, motor 2 −r
        p = tq[1] * self._k_rp  # motor 1 +p, motor 3 −p
        y = tq[2] * self._k_yaw  # motors 2, 4 +y; 1, 3 −y
        sat_pos = [False, False, False]
        sat_neg = [False, False, False]

        # Roll/pitch first: scale only if their spread cannot fit at all.
        spread = 2.0 * max(abs(r), abs(p))
        if spread > width:
            k = width / spread
            r, p = r * k, p * k
            sat_pos[0], sat_neg[0] = r > 0.0, r < 0.0
            sat_pos[1], sat_neg[1] = p > 0.0, p < 0.0
        rp = (p, -r, -p, r)
        t_lo = s_min - min(rp)
        t_hi = s_max - max(rp)
        t_new = min(max(t, t_lo), t_hi)
        thrust_changed = abs(t_new - t) > 1e-12
        base = [t_new + v for v in rp]

        # Yaw last: the largest share of it that keeps every motor in range.
        yv = (-y, y, -y, y)
        k_yaw = 1.0
        for b, dy in zip(base, yv, strict=True):
            if dy > 0.0:
                k_yaw = min(k_yaw, max(s_max - b, 0.0) / dy)
            elif dy < 0.0:
                k_yaw = min(k_yaw, max(b - s_min, 0.0) / -dy)
        if k_yaw < 1.0:
            sat_pos[2], sat_neg[2] = y > 0.0, y < 0.0
        c_min, c_max = self.config.cmd_min, self.config.cmd_max
        motor_s = [b + k_yaw * dy for b, dy in zip(base, yv, strict=True)]
        cmds = np.array([min(max(math.sqrt(max(s, 0.0)), c_min), c_max) for s in motor_s])
        return AllocationResult(cmds, tuple(sat_pos), tuple(sat_neg), thrust_changed, nan_input)  # type: ignore[arg-type]
