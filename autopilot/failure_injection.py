"""Failure injection (MAV_CMD_INJECT_FAILURE, as PX4's ``failure`` command), applied where PX4 applies
it: sensor failures on the autopilot's sensor input, motor failures in the plant.

:class:`SensorFailures` sits between the HIL decoding and the flight core: every decoded sample goes
through it and comes out unchanged (the very object) unless a failure of its unit is injected:

- GPS off: no fix reaches the flight core;
- baro off: no baro sample; stuck: each sample repeats the last reading before the failure;
- mag off; garbage: each sample is a random field of the earth field's size (seeded generator);
- gyro / accel stuck: each IMU frame repeats that sensor's last reading before the failure (frames
  cannot be dropped: the plant waits for each answer);
- type OK repairs the unit.

The autopilot then notices only what its sensors show (the estimator's gates and timeouts, the
failsafes, the attitude failure detector). :class:`FailureCommands` is the command handler; a motor
failure is forwarded to the plant over the HIL link (shared/CONTRACT.md). Nothing is accepted unless
SYS_FAILURE_EN is 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.paramspec import param
from autopilot.services.commands import CommandRequest, CommandResult, CommandServer
from autopilot.services.statustext import StatusText
from autopilot.topics import BaroSample, GnssFix, ImuSample, MagSample
from flightkit.transport import mavlink

GARBAGE_FIELD_STD_GAUSS = 0.5
"""Spread of a garbage magnetometer reading per axis (the earth field is ~0.5 gauss)."""
GARBAGE_SEED = 16
"""Seed of the garbage generator: the same injection gives the same garbage."""

GYRO, ACCEL, MAG, BARO, GPS = (
    mavlink.FAILURE_UNIT_SENSOR_GYRO, mavlink.FAILURE_UNIT_SENSOR_ACCEL, mavlink.FAILURE_UNIT_SENSOR_MAG,
    mavlink.FAILURE_UNIT_SENSOR_BARO, mavlink.FAILURE_UNIT_SENSOR_GPS,
)
MOTOR = mavlink.FAILURE_UNIT_SYSTEM_MOTOR
OK, OFF, STUCK, GARBAGE, WRONG = (
    mavlink.FAILURE_TYPE_OK, mavlink.FAILURE_TYPE_OFF, mavlink.FAILURE_TYPE_STUCK,
    mavlink.FAILURE_TYPE_GARBAGE, mavlink.FAILURE_TYPE_WRONG,
)
SENSOR_FAILURES: dict[int, frozenset[int]] = {
    GPS: frozenset({OFF}),
    BARO: frozenset({OFF, STUCK}),
    MAG: frozenset({OFF, GARBAGE}),
    GYRO: frozenset({STUCK}),
    ACCEL: frozenset({STUCK}),
}
"""The failure types each sensor unit takes (besides OK)."""
MOTOR_FAILURES = frozenset({OK, OFF, WRONG})
MOTORS = 4


def unit_name(unit: int) -> str:
    """``gps``, ``motor``, ... for a FAILURE_UNIT value."""
    entry = mavlink.enums["FAILURE_UNIT"].get(unit)
    if entry is None:
        return f"unit {unit}"
    return entry.name.removeprefix("FAILURE_UNIT_SENSOR_").removeprefix("FAILURE_UNIT_SYSTEM_").lower()


def type_name(failure_type: int) -> str:
    """``off``, ``stuck``, ... for a FAILURE_TYPE value."""
    entry = mavlink.enums["FAILURE_TYPE"].get(failure_type)
    return entry.name.removeprefix("FAILURE_TYPE_").lower() if entry is not None else f"type {failure_type}"


@dataclass
class FailureInjectionConfig:
    """Whether MAV_CMD_INJECT_FAILURE is accepted (PX4's name)."""

    enabled: int = param(
        "SYS_FAILURE_EN", 0, 0, 1, "", "1: accept MAV_CMD_INJECT_FAILURE (testing only)", is_int=True
    )


class SensorFailures:
    """The injected sensor failures, applied to each decoded sample."""

    def __init__(self) -> None:
        self.failures: dict[int, int] = {}
        """Unit → failure type in force."""
        self._rng = np.random.default_rng(GARBAGE_SEED)
        self._last_imu: ImuSample | None = None
        self._last_baro: BaroSample | None = None

    def inject(self, unit: int, failure_type: int) -> None:
        """Fail ``unit`` in the way ``failure_type`` says (OK repairs it); ``ValueError`` for a unit or
        type this input cannot fail."""
        if unit not in SENSOR_FAILURES:
            raise ValueError(f"{unit_name(unit)} failures are not supported")
        if failure_type == OK:
            self.failures.pop(unit, None)
        elif failure_type in SENSOR_FAILURES[unit]:
            self.failures[unit] = failure_type
        else:
            kinds = ", ".join(type_name(t) for t in sorted(SENSOR_FAILURES[unit]))
            raise ValueError(f"{unit_name(unit)} takes {kinds} (or ok), not {type_name(failure_type)}")

    def gps(self, sample: GnssFix) -> GnssFix | None:
        """A fix, or None while the GPS is off."""
        return None if GPS in self.failures else sample

    def imu(self, sample: ImuSample) -> ImuSample:
        """An IMU frame, its gyro or accel (or both) stuck at the last reading before the failure."""
        gyro_stuck, accel_stuck = GYRO in self.failures, ACCEL in self.failures
        last = self._last_imu
        if last is None or not (gyro_stuck or accel_stuck):
            self._last_imu = sample
            return sample
        stuck = ImuSample(
            sample.time_us,
            last.accel_frd_mps2 if accel_stuck else sample.accel_frd_mps2,
            last.gyro_frd_rps if gyro_stuck else sample.gyro_frd_rps,
        )
        self._last_imu = stuck
        return stuck

    def baro(self, sample: BaroSample | None) -> BaroSample | None:
        """A baro sample: none while off, the last reading before the failure while stuck."""
        failure = self.failures.get(BARO)
        if sample is None or failure == OFF:
            return None
        if failure == STUCK and self._last_baro is not None:
            return BaroSample(sample.time_us, self._last_baro.pressure_alt_m)
        self._last_baro = sample
        return sample

    def mag(self, sample: MagSample | None) -> MagSample | None:
        """A magnetometer sample: none while off, random while garbage."""
        failure = self.failures.get(MAG)
        if sample is None or failure is None:
            return sample
        if failure == OFF:
            return None
        return MagSample(sample.time_us, self._rng.normal(0.0, GARBAGE_FIELD_STD_GAUSS, 3))


class FailureCommands:
    """MAV_CMD_INJECT_FAILURE (420): param1 unit, param2 type, param3 instance (motor 1–4, 0 all),
    param4 a degraded motor's thrust fraction. ``forward_motor(type, instance, thrust_frac)`` sends a
    motor failure to the plant and says whether it could."""

    def __init__(
        self,
        enabled: Callable[[], bool],
        sensors: SensorFailures,
        forward_motor: Callable[[int, int, float], bool],
        statustext: StatusText,
    ) -> None:
        self.enabled = enabled
        self.sensors = sensors
        self.forward_motor = forward_motor
        self.statustext = statustext

    def register(self, server: CommandServer) -> None:
        """Handle MAV_CMD_INJECT_FAILURE on ``server``."""
        server.register(mavlink.MAV_CMD_INJECT_FAILURE, self.inject)

    def inject(self, request: CommandRequest) -> CommandResult:
        """Apply or forward one failure; refused while SYS_FAILURE_EN is 0."""
        if not self.enabled():
            return CommandResult.denied("Failure injection disabled (SYS_FAILURE_EN 0)")
        unit_value, type_value, instance_value, fraction = request.params[:4]
        numbers = (unit_value, type_value, instance_value)
        if not all(math.isfinite(v) and float(v).is_integer() for v in numbers):
            return CommandResult.denied("unit, type and instance must be whole numbers")
        unit, failure_type, instance = int(unit_value), int(type_value), int(instance_value)
        subject = unit_name(unit)
        if unit == MOTOR:
            if failure_type not in MOTOR_FAILURES:
                why = f"motor takes ok, off or wrong, not {type_name(failure_type)}"
                return CommandResult(mavlink.MAV_RESULT_UNSUPPORTED, why)
            if not 0 <= instance <= MOTORS:
                return CommandResult.denied(f"motor {instance}: motors are 1-{MOTORS}, 0 all")
            if not self.forward_motor(failure_type, instance, fraction):
                return CommandResult.temporarily_rejected("no plant to fail a motor in yet")
            subject = f"motor {instance or 'all'}"
        else:
            try:
                self.sensors.inject(unit, failure_type)
            except ValueError as exc:
                return CommandResult(mavlink.MAV_RESULT_UNSUPPORTED, str(exc))
        if failure_type == OK:
            self.statustext.warning(f"Failure cleared: {subject}")
        else:
            self.statustext.warning(f"Failure injected: {subject} {type_name(failure_type)}")
        return CommandResult.accepted()
