"""The plant without sockets: HIL frames, their rates and content, reproducibility, model uncertainty."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2
from flightkit.transport import mavlink
from sitl.__main__ import build_config, parse_args
from sitl.plant import Plant, PlantConfig, frame_timing
from sitl.sensors.gps import GpsConfig
from sitl.wind import WindConfig
from tests.unit.sitl.helpers import airborne_at_hover, hover_command


def _decode(datagram: bytes) -> mavlink.MAVLink_message:
    (msg,) = mavlink.MAVLink(None).parse_buffer(datagram)
    return msg


def _fly(plant: Plant, frames: int, commands: tuple[float, float, float, float]) -> list[list[bytes]]:
    out = []
    for _ in range(frames):
        out.append(plant.frame())
        plant.advance(commands)
    return out


def test_one_second_has_the_configured_message_and_field_rates(airframe: Airframe) -> None:
    plant = Plant(PlantConfig(airframe))
    messages = [_decode(d) for frame in _fly(plant, 250, (0.0,) * 4) for d in frame]
    kinds = Counter(m.get_type() for m in messages)
    assert kinds == {"HIL_SENSOR": 250, "HIL_GPS": 10, "HIL_STATE_QUATERNION": 50}
    sensors = [m for m in messages if m.get_type() == "HIL_SENSOR"]
    assert [m.time_usec for m in sensors] == [k * 4000 for k in range(250)]
    assert all(m.fields_updated & 0x3F == 0x3F for m in sensors)
    assert sum(m.fields_updated & 0x1C0 == 0x1C0 for m in sensors) == 50
    assert sum(m.fields_updated & 0x1A00 == 0x1A00 for m in sensors) == 50  # abs_pressure, alt, temperature
    assert all(m.fields_updated & ~0x1BFF == 0 for m in sensors)  # no diff_pressure, nothing else
    assert plant.time_us == 1_000_000


def test_each_frame_sends_gps_then_truth_then_sensor(airframe: Airframe) -> None:
    first = [_decode(d).get_type() for d in Plant(PlantConfig(airframe)).frame()]
    assert first == ["HIL_GPS", "HIL_STATE_QUATERNION", "HIL_SENSOR"]


def test_at_rest_at_home_the_noiseless_messages_read_home(airframe: Airframe) -> None:
    plant = Plant(PlantConfig(airframe).noiseless())
    gps, truth, sensor = (_decode(d) for d in plant.frame())
    assert (sensor.xacc, sensor.yacc, sensor.zacc) == pytest.approx((0.0, 0.0, -GRAVITY_MPS2))
    assert (sensor.xgyro, sensor.ygyro, sensor.zgyro) == (0.0, 0.0, 0.0)
    assert sensor.pressure_alt == pytest.approx(488.0)
    assert sensor.abs_pressure == pytest.approx(955.98, abs=0.05)
    assert math.sqrt(sensor.xmag**2 + sensor.ymag**2 + sensor.zmag**2) == pytest.approx(0.48, abs=1e-6)
    assert (gps.lat, gps.lon, gps.alt, gps.fix_type, gps.satellites_visible) == (
        473977420, 85455940, 488000, 3, 12
    )
    assert (gps.eph, gps.epv, gps.vel, gps.cog) == (50, 80, 0, 65535)
    assert list(truth.attitude_quaternion) == [1.0, 0.0, 0.0, 0.0]
    assert (truth.lat, truth.lon, truth.alt) == (473977420, 85455940, 488000)
    assert truth.zacc == round(-1000.0)


def test_truth_reports_velocity_and_airspeed_in_wind(airframe: Airframe) -> None:
    c = hover_command(airframe)
    config = PlantConfig(airframe, wind=WindConfig(mean_ned_mps=(0.0, 4.0, 0.0))).noiseless()
    plant = Plant(config, airborne_at_hover(airframe, -20.0))
    truths = [_decode(d) for frame in _fly(plant, 250, (c,) * 4) for d in frame]
    last = [m for m in truths if m.get_type() == "HIL_STATE_QUATERNION"][-1]
    # after 1 s the wind has pushed it east (cm/s) and the air flows past it at 4 m/s minus that
    assert last.vy > 50
    assert last.true_airspeed == pytest.approx(400 - last.vy, abs=2)
    assert last.ind_airspeed < last.true_airspeed  # thinner air at 508 m AMSL


def test_same_seed_gives_a_byte_identical_stream_and_another_seed_does_not(airframe: Airframe) -> None:
    config = PlantConfig(airframe, wind=WindConfig(mean_ned_mps=(2.0, 1.0, 0.0)))
    commands = (0.75, 0.74, 0.76, 0.75)
    a = _fly(Plant(config), 500, commands)
    b = _fly(Plant(config), 500, commands)
    c = _fly(Plant(PlantConfig(airframe, seed=1, wind=config.wind)), 500, commands)
    sensors = [[frame[-1] for frame in run] for run in (a, b, c)]
    assert all(_decode(d).get_type() == "HIL_SENSOR" for d in sensors[0])
    assert sensors[0] == sensors[1]
    assert a == b
    assert sensors[0] != sensors[2]


def test_each_sensor_has_its_own_stream(airframe: Airframe) -> None:
    # GPS latency changes when GPS fixes go out, never the IMU samples
    a = _fly(Plant(PlantConfig(airframe)), 100, (0.0,) * 4)
    b = _fly(Plant(PlantConfig(airframe, gps=GpsConfig(latency_ms=60.0))), 100, (0.0,) * 4)
    imu = [[(m.xacc, m.ygyro) for m in (_decode(frame[-1]) for frame in run)] for run in (a, b)]
    assert imu[0] == imu[1]


def test_gps_latency_delays_the_fix_behind_the_truth(airframe: Airframe) -> None:
    config = PlantConfig(airframe, gps=GpsConfig(latency_ms=100.0)).noiseless()
    messages = [(_decode(d)) for frame in _fly(Plant(config), 250, (1.0,) * 4) for d in frame]
    gps = [m for m in messages if m.get_type() == "HIL_GPS"]
    truth = {m.time_usec: m for m in messages if m.get_type() == "HIL_STATE_QUATERNION"}
    assert gps[0].time_usec == 100_000
    for fix in gps[3:]:
        assert fix.alt == truth[fix.time_usec - 100_000].alt != truth[fix.time_usec].alt


def test_mass_and_inertia_scale_change_the_true_airframe_only(airframe: Airframe) -> None:
    config = build_config(parse_args(["--mass-scale", "1.2", "--inertia-scale", "0.5"]))
    assert config.airframe.mass_kg == pytest.approx(1.2 * airframe.mass_kg)
    assert config.airframe.inertia_zz_kgm2 == pytest.approx(0.5 * airframe.inertia_zz_kgm2)
    # the nominal hover command no longer carries the heavier vehicle
    plant = Plant(config, airborne_at_hover(airframe, -20.0))
    c = hover_command(airframe)
    _fly(plant, 250, (c,) * 4)
    assert plant.state.vel_ned_mps[2] > 1.0


def test_no_noise_flag_turns_noise_and_gusts_off() -> None:
    config = build_config(parse_args(["--no-noise", "--wind", "3,0,0"]))
    assert config.imu.accel_noise_std_mps2 == 0.0 and config.imu.gyro_bias_initial_std_rps == 0.0
    assert config.wind.gust_stds_mps() == (0.0, 0.0, 0.0)
    assert config.wind.mean_ned_mps == (3.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("physics_hz", "imu_hz", "ok"),
    [(1000, 250, True), (2000, 500, True), (1000, 300, False), (1000, 2000, False), (3000, 250, False)],
)
def test_frame_timing_needs_whole_steps_per_frame(physics_hz: float, imu_hz: float, ok: bool) -> None:
    if ok:
        step_us, steps = frame_timing(physics_hz, imu_hz)
        assert step_us * steps == 1_000_000 / imu_hz
    else:
        with pytest.raises(ValueError):
            frame_timing(physics_hz, imu_hz)
