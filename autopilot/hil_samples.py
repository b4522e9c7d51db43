"""The plant's HIL messages as :mod:`autopilot.topics` samples (shared/CONTRACT.md "Plant ⇄ autopilot").

The one decoding of HIL_SENSOR, HIL_GPS and BATTERY_STATUS: the HIL link (:mod:`autopilot.hil`) uses
it on what arrives over UDP, and anything that runs the flight core on the plant's frames in process
(the benchmarks) uses it on the same packets, so both see the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.topics import BaroSample, BatterySample, GnssFix, ImuSample, MagSample
from flightkit.hil import HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, HIL_SENSOR_MAG
from flightkit.transport import mavlink

_IMU_BITS = HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO
_CELL_UNUSED = 65535  # BATTERY_STATUS voltages[] of a cell not present


@dataclass(frozen=True)
class SensorFrame:
    """The samples of one HIL_SENSOR, all stamped with its ``time_usec`` (µs, simulated)."""

    imu: ImuSample
    baro: BaroSample | None  # when the pressure altitude was updated
    mag: MagSample | None  # when the three magnetometer axes were updated


def sensor_frame(msg: mavlink.MAVLink_hil_sensor_message) -> SensorFrame | None:
    """The samples of a HIL_SENSOR; None unless all accelerometer and gyroscope axes were updated."""
    t_us = msg.time_usec
    updated = msg.fields_updated
    if updated & _IMU_BITS != _IMU_BITS:
        return None
    imu = ImuSample(
        t_us, np.array([msg.xacc, msg.yacc, msg.zacc]), np.array([msg.xgyro, msg.ygyro, msg.zgyro])
    )
    baro = BaroSample(t_us, msg.pressure_alt) if updated & mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT else None
    mag = MagSample(t_us, np.array([msg.xmag, msg.ymag, msg.zmag])) if updated & HIL_SENSOR_MAG else None
    return SensorFrame(imu, baro, mag)


def gnss_fix(msg: mavlink.MAVLink_hil_gps_message) -> GnssFix:
    """A HIL_GPS fix as the receiver gives it: geodetic (deg, m AMSL), velocity and accuracies in SI
    units (the estimator places it in its local frame: :mod:`autopilot.estimation.origin`)."""
    return GnssFix(
        time_us=msg.time_usec,
        lat_deg=msg.lat * 1e-7,
        lon_deg=msg.lon * 1e-7,
        alt_m=msg.alt * 1e-3,
        vel_ned_mps=np.array([msg.vn, msg.ve, msg.vd]) * 0.01,
        eph_m=msg.eph * 0.01,
        epv_m=msg.epv * 0.01,
        fix_type=msg.fix_type,
        satellites=msg.satellites_visible,
    )


def battery_sample(msg: mavlink.MAVLink_battery_status_message, time_us: int) -> BatterySample:
    """A BATTERY_STATUS as a sample: the pack voltage is the sum of the cells reported (MAVLink puts a
    pack of unknown cells in ``voltages[0]``); -1 current or remaining means not reported."""
    cells = [v for v in msg.voltages if v != _CELL_UNUSED]
    return BatterySample(
        time_us=time_us,
        voltage_v=sum(cells) * 1e-3,
        current_a=msg.current_battery * 1e-2 if msg.current_battery != -1 else float("nan"),
        consumed_mah=float(msg.current_consumed) if msg.current_consumed != -1 else float("nan"),
        remaining_frac=msg.battery_remaining * 1e-2 if msg.battery_remaining != -1 else None,
        cells=len(cells),
    )
