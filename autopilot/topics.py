"""The autopilot's internal messages: what flows between estimator, reference, controllers and mixer.

Like PX4's uORB messages, each carries a microsecond timestamp on simulated time, units and frames
in its field names, and NaN in a setpoint field means "not controlled". Frames: NED world, FRD body,
quaternions (w, x, y, z) body → NED (see :mod:`flightkit.frames`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _zeros3() -> np.ndarray:
    return np.zeros(3)


@dataclass
class ImuSample:
    """One IMU frame from HIL_SENSOR."""

    time_us: int
    accel_frd_mps2: np.ndarray  # specific force, body FRD (m/s²); about (0, 0, -9.81) at rest
    gyro_frd_rps: np.ndarray  # angular rate, body FRD (rad/s)


@dataclass
class GnssFix:
    """One GPS fix from HIL_GPS as the receiver gives it (geodetic)."""

    time_us: int
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL
    vel_ned_mps: np.ndarray
    eph_m: float  # horizontal position accuracy (m)
    epv_m: float  # vertical position accuracy (m)
    fix_type: int  # 3 = 3D fix
    satellites: int


@dataclass
class GpsSample:
    """One GPS fix converted to NED around the local origin (:mod:`autopilot.estimation.origin`)."""

    time_us: int
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    eph_m: float  # horizontal position accuracy (m)
    epv_m: float  # vertical position accuracy (m)
    fix_type: int  # 3 = 3D fix
    satellites: int


@dataclass
class BaroSample:
    """Barometric altitude from HIL_SENSOR."""

    time_us: int
    pressure_alt_m: float  # ISA pressure altitude AMSL (m)


@dataclass
class MagSample:
    """Magnetometer from HIL_SENSOR."""

    time_us: int
    field_frd_gauss: np.ndarray  # earth field in body FRD (gauss)


@dataclass(frozen=True)
class BatterySample:
    """The plant's pack monitor, from BATTERY_STATUS on the HIL link (a smart battery's fuel gauge)."""

    time_us: int  # the newest frame's time when it arrived (BATTERY_STATUS has no timestamp)
    voltage_v: float  # pack voltage under load (V)
    current_a: float  # current drawn (A); NaN if not reported
    consumed_mah: float  # charge drawn (mAh); NaN if not reported
    remaining_frac: float | None  # charge left, 0…1; None if not reported
    cells: int  # cells with a reported voltage


@dataclass
class EstimatedState:
    """The estimator's output (PX4: vehicle_local_position + vehicle_attitude + angular_velocity)."""

    time_us: int
    pos_ned_m: np.ndarray = field(default_factory=_zeros3)
    vel_ned_mps: np.ndarray = field(default_factory=_zeros3)
    quat_wxyz: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    rates_frd_rps: np.ndarray = field(default_factory=_zeros3)  # gyro minus estimated bias
    accel_ned_mps2: np.ndarray = field(default_factory=_zeros3)  # kinematic acceleration (gravity removed)
    valid: bool = False  # True once aligned and every state is usable for control


@dataclass
class ReferenceHorizon:
    """The time-parametrised reference over a horizon: row k is the reference at t0 + k·dt.

    Row 0 is "now". Arrays are (N+1, 3) NED; ``yaw_rad`` is (N+1,).
    """

    time_us: int
    dt_s: float
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    acc_ned_mps2: np.ndarray
    yaw_rad: np.ndarray


@dataclass
class AttitudeThrustSetpoint:
    """What a position controller asks of the inner loop (PX4: vehicle_attitude_setpoint)."""

    time_us: int
    quat_wxyz: np.ndarray  # desired attitude, body FRD → NED
    thrust_n: float  # collective thrust along body -z (N), >= 0
    acc_cmd_ned_mps2: np.ndarray = field(default_factory=_zeros3)  # the acceleration it came from
    reference: ReferenceHorizon | None = None
    """The reference horizon the position controller tracked in this step: its vertical rows are the
    altitude reference of a vehicle level that closes the altitude loop itself (``mpc-att``)."""
    rate_max_frd_rps: np.ndarray | None = None
    """A tighter bound on the body rates (FRD, rad/s, per axis) for the vehicle level, e.g. from
    touchdown until disarm; None: its own ``MC_*RATE_MAX``."""


@dataclass
class RateThrustSetpoint:
    """What the attitude controller asks of the rate controller (PX4: vehicle_rates_setpoint)."""

    time_us: int
    rates_frd_rps: np.ndarray
    thrust_n: float


@dataclass
class TorqueThrustSetpoint:
    """What a vehicle-level controller asks of the allocator: eq 10's u1 (thrust) and u2..u4 (torques)."""

    time_us: int
    torque_frd_nm: np.ndarray  # roll, pitch, yaw torque, body FRD (N m)
    thrust_n: float  # collective thrust along body -z (N)
    rates_frd_rps: np.ndarray | None = None
    """The body rates (FRD, rad/s) the command is for: the rate loop's setpoint, or the rates an MPC
    plans for the next step; None if the controller does not say."""


@dataclass(frozen=True)
class MissionItem:
    """One stored mission item (MISSION_ITEM_INT, validated and normalised by the mission server).

    ``lat_deg``/``lon_deg`` are NaN for items without a position; ``alt_m`` is relative to home when
    ``alt_relative`` is true, AMSL otherwise. ``params`` are param1…param4 as sent.
    """

    seq: int
    command: int  # MAV_CMD
    frame: int  # MAV_FRAME as received
    params: tuple[float, float, float, float]
    lat_deg: float
    lon_deg: float
    alt_m: float
    alt_relative: bool
    autocontinue: bool = True
