"""The plant's HIL packets decode into the samples the flight core takes (autopilot.hil_samples)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.hil_samples import gnss_fix, sensor_frame
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2
from flightkit.hil import HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO, HIL_SENSOR_MAG
from flightkit.transport import mavlink
from sitl.plant import Plant, PlantConfig
from sitl.sensors.mag import MagConfig


def _decoded_frames(frames: int) -> list[list[mavlink.MAVLink_message]]:
    """The packets of the first frames of a noiseless plant standing level at home, decoded."""
    plant = Plant(PlantConfig(load_airframe()).noiseless())
    decoder = mavlink.MAVLink(None)
    out = []
    for _ in range(frames):
        out.append([decoder.decode(bytearray(packet)) for packet in plant.frame()])
        plant.advance((0.0, 0.0, 0.0, 0.0))
    return out


def test_a_plant_at_rest_decodes_to_gravity_home_altitude_the_field_and_the_origin() -> None:
    # GIVEN one second of frames from a noiseless plant standing level at home
    config = PlantConfig(load_airframe())
    home = config.home
    frames = _decoded_frames(250)
    # WHEN each HIL_SENSOR and HIL_GPS is decoded
    sensors = [sensor_frame(m) for f in frames for m in f if m.get_type() == "HIL_SENSOR"]
    fixes = [gnss_fix(m) for f in frames for m in f if m.get_type() == "HIL_GPS"]
    # THEN every frame is an IMU sample of gravity at its own time, with baro and mag at 50 Hz
    assert len(sensors) == 250 and all(s is not None for s in sensors)
    assert [s.imu.time_us for s in sensors] == [k * 4000 for k in range(250)]
    for s in sensors:
        np.testing.assert_allclose(s.imu.accel_frd_mps2, [0.0, 0.0, -GRAVITY_MPS2], atol=1e-5)
        np.testing.assert_allclose(s.imu.gyro_frd_rps, 0.0, atol=1e-9)
    baros = [s.baro for s in sensors if s.baro is not None]
    mags = [s.mag for s in sensors if s.mag is not None]
    assert len(baros) == len(mags) == 50
    assert all(b.pressure_alt_m == pytest.approx(home.alt_m, abs=1e-3) for b in baros)
    for m in mags:
        np.testing.assert_allclose(m.field_frd_gauss, MagConfig().field_ned_gauss(), atol=1e-6)
    # AND the 10 Hz GPS fixes are at home (geodetic, as the receiver gives them), at rest, with the
    # plant's reported accuracy
    assert len(fixes) == 10
    for fix in fixes:
        np.testing.assert_allclose(home.ned_of(fix.lat_deg, fix.lon_deg, fix.alt_m), 0.0, atol=0.01)
        np.testing.assert_allclose(fix.vel_ned_mps, 0.0)
        assert (fix.eph_m, fix.epv_m, fix.fix_type) == (0.5, 0.8, 3)


@pytest.mark.parametrize("missing", [mavlink.HIL_SENSOR_UPDATED_ZACC, mavlink.HIL_SENSOR_UPDATED_XGYRO])
def test_a_hil_sensor_without_every_accel_and_gyro_axis_is_no_frame(missing: int) -> None:
    updated = (HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO) & ~missing
    msg = mavlink.MAVLink_hil_sensor_message(4000, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 1000, 0, 100, 15, updated, 0)
    assert sensor_frame(msg) is None


def test_baro_and_mag_come_only_with_their_bits() -> None:
    # GIVEN a HIL_SENSOR carrying baro and mag values
    imu_only = HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO
    msg = mavlink.MAVLink_hil_sensor_message(8000, 0, 0, -9.8, 0, 0, 0, 0.2, 0, 0.4, 950, 0, 488, 15, 0, 0)
    # WHEN only the IMU bits are set, THEN neither is a sample
    msg.fields_updated = imu_only
    frame = sensor_frame(msg)
    assert frame is not None and frame.baro is None and frame.mag is None
    # WHEN the pressure altitude bit is set, THEN the baro sample is that altitude
    msg.fields_updated = imu_only | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
    frame = sensor_frame(msg)
    assert frame is not None and frame.mag is None
    assert frame.baro is not None and frame.baro.pressure_alt_m == 488.0
    # WHEN the three magnetometer bits are set, THEN the mag sample is the field
    msg.fields_updated = imu_only | HIL_SENSOR_MAG
    frame = sensor_frame(msg)
    assert frame is not None and frame.baro is None and frame.mag is not None
    np.testing.assert_allclose(frame.mag.field_frd_gauss, [0.2, 0.0, 0.4], rtol=1e-6)
