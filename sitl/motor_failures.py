"""Motor failures: the thrust each motor can still give, changed on simulated time (pure, no I/O).

A failure takes motor N (1–4) down to a fraction of the thrust it is commanded (0: off) from a
given time on. Thrust goes with the square of rotor speed, so a motor at thrust fraction f turns at
√f of its commanded speed (its reaction torque on yaw drops as its thrust does). The plant's
``--motor-failure N:FRACTION[@T_S]`` and MAV_CMD_INJECT_FAILURE forwarded by the autopilot over the
HIL link (shared/CONTRACT.md) both become :class:`MotorFailure` s, scheduled on one
:class:`MotorHealth`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightkit.transport import mavlink

MOTORS = 4
DEGRADED_THRUST_FRAC = 0.7
"""Thrust fraction of a "wrong" (degraded) motor when the command's param4 gives none (contract)."""


@dataclass(frozen=True)
class MotorFailure:
    """Motor ``motor`` (1–4) gives ``thrust_frac`` (0 off … 1 healthy) of its thrust from ``at_s``
    (simulated s) on."""

    motor: int
    thrust_frac: float
    at_s: float = 0.0

    def __post_init__(self) -> None:
        if not 1 <= self.motor <= MOTORS:
            raise ValueError(f"motor {self.motor}: motors are 1-{MOTORS}")
        if not 0.0 <= self.thrust_frac <= 1.0:
            raise ValueError(f"thrust fraction {self.thrust_frac:g} is not in [0, 1]")
        if not (math.isfinite(self.at_s) and self.at_s >= 0.0):
            raise ValueError(f"time {self.at_s:g} s is not >= 0")


def parse_motor_failure(text: str) -> MotorFailure:
    """``N:FRACTION[@T_S]`` (e.g. ``2:0`` motor 2 off from the start, ``1:0.6@20`` motor 1 at 60 %
    thrust from 20 s); ``ValueError`` saying what is wrong."""
    head, _, at = text.partition("@")
    motor, sep, fraction = head.partition(":")
    try:
        if not sep:
            raise ValueError
        return MotorFailure(int(motor), float(fraction), float(at) if at else 0.0)
    except ValueError as exc:
        detail = f": {exc}" if str(exc) else ""
        raise ValueError(f"{text!r} is not N:FRACTION[@T_S]{detail}") from None


def failures_of_command(
    failure_type: int, instance: int, thrust_frac: float, now_s: float
) -> list[MotorFailure]:
    """The failures of a MAV_CMD_INJECT_FAILURE for unit motor: ``failure_type`` FAILURE_TYPE_OK
    (healthy again), OFF or WRONG (``thrust_frac`` of thrust; 0 or NaN: :data:`DEGRADED_THRUST_FRAC`),
    ``instance`` the motor (0: every motor), from ``now_s`` on. ``ValueError`` for other types."""
    if failure_type == mavlink.FAILURE_TYPE_OK:
        frac = 1.0
    elif failure_type == mavlink.FAILURE_TYPE_OFF:
        frac = 0.0
    elif failure_type == mavlink.FAILURE_TYPE_WRONG:
        frac = thrust_frac if math.isfinite(thrust_frac) and thrust_frac > 0.0 else DEGRADED_THRUST_FRAC
    else:
        raise ValueError(f"motor failure type {failure_type} is not supported (ok, off, wrong)")
    motors = range(1, MOTORS + 1) if instance == 0 else (instance,)
    return [MotorFailure(m, frac, now_s) for m in motors]


class MotorHealth:
    """What each motor can still give; healthy until a scheduled failure's time comes."""

    def __init__(self) -> None:
        self._pending: list[MotorFailure] = []
        self._speed_factors: list[float] = [1.0] * MOTORS
        self.failed = False
        """True once any motor is below full thrust."""

    def schedule(self, failure: MotorFailure) -> None:
        """Apply ``failure`` once simulated time reaches its ``at_s`` (at once if it has)."""
        self._pending.append(failure)
        self._pending.sort(key=lambda f: f.at_s)

    def update(self, t_s: float) -> list[MotorFailure]:
        """Apply the failures due at ``t_s`` (simulated s); those that took effect now."""
        applied = []
        while self._pending and self._pending[0].at_s <= t_s:
            f = self._pending.pop(0)
            self._speed_factors[f.motor - 1] = math.sqrt(f.thrust_frac)
            applied.append(f)
        if applied:
            self.failed = any(k < 1.0 for k in self._speed_factors)
        return applied

    @property
    def speed_factors(self) -> tuple[float, ...] | None:
        """Each motor's fraction of its commanded speed; None while every motor is healthy."""
        return tuple(self._speed_factors) if self.failed else None
