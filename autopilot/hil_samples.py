"""The plant's HIL messages as :mod:`autopilot.topics` samples (shared/CONTRACT.md "Plant ⇄ autopilot").

The one decoding of HIL_SENSOR and HIL_GPS: the HIL link (:mod:`autopilot.hil`) uses it on what
arrives over UDP, and anything that runs the flight core on the plant's frames in process (the
benchmarks) uses it on the same packets, so both see the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.topics import BaroSample, GpsSample, ImuSample, MagSample
from flightkit.frames import geodetic_to_ned
from flightkit.hil import HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, HIL_SENSOR_MAG
from flightkit.transport import mavlink

_IMU_BITS = HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO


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


def gps_position(msg: mavlink.MAVLink_hil_gps_message) -> tuple[float, float, float]:
    """A HIL_GPS position: latitude, longitude (deg) and altitude (m AMSL)."""
    return msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3


def gps_sample(
    msg: mavlink.MAVLink_hil_gps_message, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m: float
) -> GpsSample:
    """A HIL_GPS fix in NED around the origin (deg, deg, m AMSL); velocity and accuracies in SI units."""
    lat_deg, lon_deg, alt_m = gps_position(msg)
    return GpsSample(
        time_us=msg.time_usec,
        pos_ned_m=geodetic_to_ned(lat_deg, lon_deg, alt_m, origin_lat_deg, origin_lon_deg, origin_alt_m),
        vel_ned_mps=np.array([msg.vn, msg.ve, msg.vd]) * 0.01,
        eph_m=msg.eph * 0.01,
        epv_m=msg.epv * 0.01,
        fix_type=msg.fix_type,
        satellites=msg.satellites_visible,
    )
