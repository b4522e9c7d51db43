"""The scenario flags (docs/plant.md, "Scenario flags"): model error, GPS noise, gust steps, payload
changes, each acting on the plant as documented and leaving it unchanged at its default."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightkit.airframe import Airframe, load_airframe
from flightkit.frames import GRAVITY_MPS2
from sitl.__main__ import build_config, parse_args, scenario_changes
from sitl.dynamics import PlantState, QuadrotorModel
from sitl.plant import Plant, PlantConfig
from sitl.sensors.gps import Gps, GpsConfig
from sitl.wind import GustStep, Wind, WindConfig
from tests.unit.sitl.helpers import airborne_at_hover, hover_command, run

EVERY_SCENARIO_FLAG_AT_ITS_DEFAULT = [
    "--thrust-coeff-scale", "1", "--torque-coeff-scale", "1", "--motor-tau-scale", "1",
    "--motor-max-scale", "1", "--drag-scale", "1", "--cg-offset", "0,0,0", "--gps-noise-scale", "1",
]


def _airframe(*flags: str) -> Airframe:
    return build_config(parse_args(list(flags))).airframe


def _vertical_accel_mps2(model: QuadrotorModel, state: PlantState, command: float) -> float:
    """Down acceleration (m/s²) over the first 10 ms with ``command`` on every motor."""
    end = run(model, state, (command,) * 4, 0.01)
    return (end.vel_ned_mps[2] - state.vel_ned_mps[2]) / 0.01


def test_scenario_flags_at_their_defaults_leave_the_plant_as_it_was() -> None:
    # GIVEN no scenario flag, and every one given its default value explicitly
    nominal = PlantConfig(load_airframe(), wind=WindConfig(), gps=GpsConfig())
    for argv in ([], EVERY_SCENARIO_FLAG_AT_ITS_DEFAULT):
        config = build_config(parse_args(argv))
        # THEN the true airframe is the file's, bit for bit, and nothing else is added
        assert config.airframe == nominal.airframe
        assert (config.wind, config.gps) == (nominal.wind, nominal.gps)
        assert (config.cg_offset_frd_m, config.payload_changes) == ((0.0, 0.0, 0.0), ())
        assert scenario_changes(parse_args(argv)) == []


def test_a_weaker_thrust_coefficient_needs_more_rotor_speed_to_hover(airframe: Airframe) -> None:
    # GIVEN the true b 10 % below the nominal one
    weak = _airframe("--thrust-coeff-scale", "0.9", "--drag-scale", "0")
    assert weak.thrust_coeff_n_s2 == pytest.approx(0.9 * airframe.thrust_coeff_n_s2, rel=1e-15)
    # THEN the nominal hover command sinks it at 0.1 g, and hover needs 1/√0.9 of the speed
    model = QuadrotorModel(weak)
    nominal_command = hover_command(airframe)
    assert _vertical_accel_mps2(model, airborne_at_hover(airframe), nominal_command) == pytest.approx(
        0.1 * GRAVITY_MPS2, rel=1e-3)
    assert weak.hover_rotor_speed_radps == pytest.approx(airframe.hover_rotor_speed_radps / math.sqrt(0.9))
    held = _vertical_accel_mps2(model, airborne_at_hover(weak), hover_command(weak))
    assert held == pytest.approx(0.0, abs=1e-9)


def test_the_torque_coefficient_scales_the_yaw_torque_only(airframe: Airframe) -> None:
    # GIVEN motors 2 and 4 faster than 1 and 3, with d at 1 and at 1.2 times the nominal one
    speeds_sq = (300.0**2, 320.0**2, 300.0**2, 320.0**2)
    nominal = QuadrotorModel(airframe).mixer.wrench(*speeds_sq)
    scaled = QuadrotorModel(_airframe("--torque-coeff-scale", "1.2")).mixer.wrench(*speeds_sq)
    # THEN the yaw torque is 1.2 times as large and thrust, roll and pitch are unchanged
    assert scaled[3] == pytest.approx(1.2 * nominal[3], rel=1e-12) and nominal[3] > 0.0
    assert scaled[:3] == nominal[:3]


def test_motor_tau_and_max_scales_change_the_motor_lag_and_top_speed(airframe: Airframe) -> None:
    # GIVEN a twice slower motor with 80 % of the nominal top speed, at rest, commanded to full
    slow = _airframe("--motor-tau-scale", "2", "--motor-max-scale", "0.8")
    model = QuadrotorModel(slow)
    tau_s, w_max = airframe.motor_time_constant_s, airframe.rotor_speed_max_radps
    after_tau = run(model, PlantState(), (1.0,) * 4, tau_s).rotor_speeds_radps[0]
    settled = run(model, PlantState(), (1.0,) * 4, 20 * tau_s).rotor_speeds_radps[0]
    # THEN after one nominal time constant it has covered 1 − e^(−1/2) of the way to 0.8 ω_max
    assert after_tau == pytest.approx(0.8 * w_max * (1.0 - math.exp(-0.5)), rel=1e-9)
    assert settled == pytest.approx(0.8 * w_max, rel=1e-4)
    assert slow.max_thrust_n == pytest.approx(0.64 * airframe.max_thrust_n)


@pytest.mark.parametrize("scale", [0.0, 1.2])
def test_drag_scale_multiplies_the_drag_force(airframe: Airframe, scale: float) -> None:
    # GIVEN a level vehicle at hover in a 5 m/s north wind
    state = airborne_at_hover(airframe)
    wind = (5.0, 0.0, 0.0)
    nominal = QuadrotorModel(airframe).specific_force_frd(state, wind)
    scaled = QuadrotorModel(_airframe("--drag-scale", str(scale))).specific_force_frd(state, wind)
    # THEN the wind's push (the horizontal specific force) is `scale` times the nominal one
    assert nominal[0] == pytest.approx(0.25 * 5.0 / airframe.mass_kg)
    assert scaled[0] == pytest.approx(scale * nominal[0], abs=1e-15)


def test_a_cg_offset_makes_a_level_hover_need_differential_thrust(dragless: Airframe) -> None:
    # GIVEN the centre of gravity 2 cm forward of the rotors' centre
    offset = (0.02, 0.0, 0.0)
    model = QuadrotorModel(dragless, cg_offset_frd_m=offset)
    level = airborne_at_hover(dragless)
    # WHEN every rotor turns at the hover speed THEN the thrust behind the CoG pitches the nose down
    _, roll, pitch, _ = model.mixer.wrench(*(w * w for w in level.rotor_speeds_radps))
    weight_n = dragless.mass_kg * GRAVITY_MPS2
    assert pitch == pytest.approx(-0.02 * weight_n) and roll == 0.0
    assert run(model, level, (hover_command(dragless),) * 4, 0.2).rates_frd_rps[1] < -0.1
    # WHEN the hover is allocated through the true mixer THEN the front rotor is faster than the back
    speeds = np.sqrt(np.linalg.solve(model.mixer.matrix, [weight_n, 0.0, 0.0, 0.0]))
    assert speeds[0] > speeds[2] and speeds[0] ** 2 - speeds[2] ** 2 == pytest.approx(
        0.02 * weight_n / (dragless.arm_length_m * dragless.thrust_coeff_n_s2))
    # and held, that command keeps it level and still for 2 s
    state = PlantState(pos_ned_m=(0.0, 0.0, -10.0), rotor_speeds_radps=tuple(speeds), on_ground=False)
    end = run(model, state, tuple(speeds / dragless.rotor_speed_max_radps), 2.0)
    assert max(abs(v) for v in end.rates_frd_rps) < 1e-9 and end.quat_wxyz == pytest.approx((1, 0, 0, 0))


def test_a_cg_offset_to_the_right_rolls_right_and_its_down_part_makes_no_torque(airframe: Airframe) -> None:
    speeds_sq = (319.0**2,) * 4
    _, roll, pitch, yaw = QuadrotorModel(airframe, cg_offset_frd_m=(0.0, 0.03, 0.0)).mixer.wrench(*speeds_sq)
    assert roll > 0.0 and pitch == 0.0 and yaw == 0.0
    low = QuadrotorModel(airframe, cg_offset_frd_m=(0.0, 0.0, 0.05)).mixer.wrench(*speeds_sq)
    assert low == QuadrotorModel(airframe).mixer.wrench(*speeds_sq)


def test_gps_noise_scale_multiplies_every_gps_error_with_the_same_draws() -> None:
    # GIVEN two receivers on the same seed, one with twice the noise (the correlated part on too)
    base = GpsConfig(horizontal_bias_std_m=0.3, vertical_bias_std_m=0.5)
    errors = []
    for config in (base, base.noise_scaled(2.0)):
        gps = Gps(config, np.random.default_rng(4), 0.0, 0.0, 0.0)
        fixes = []
        for k in range(50):
            gps.measure(k * 100_000, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            fix = gps.pop_ready(k * 100_000)
            assert fix is not None
            fixes.append((fix.lat_deg, fix.lon_deg, fix.alt_m, *fix.vel_ned_mps))
        errors.append(np.array(fixes))
    # THEN every position and velocity error is exactly twice as large, the reported quality the same
    assert errors[1] == pytest.approx(2.0 * errors[0], rel=1e-9, abs=1e-12)
    assert np.all(errors[0][:, 3:] != 0.0)
    assert (base.noise_scaled(2.0).eph_cm, base.noise_scaled(2.0).epv_cm) == (base.eph_cm, base.epv_cm)
    assert build_config(parse_args(["--gps-noise-scale", "2"])).gps == GpsConfig().noise_scaled(2.0)
    assert build_config(parse_args(["--gps-noise-scale", "0"])).gps == GpsConfig().noiseless()


def test_a_gust_step_is_in_the_wind_from_its_time_for_its_duration() -> None:
    # GIVEN a 3 m/s north wind and a 4 m/s east step at 0.5 s for 0.2 s, on a 1 ms grid
    config = WindConfig(mean_ned_mps=(3.0, 0.0, 0.0), gust_std_horizontal_mps=0.0, gust_std_vertical_mps=0.0,
                        steps=(GustStep((0.0, 4.0, 0.0), 0.5, 0.2),))
    wind = Wind(config, np.random.default_rng(0), 0.001)
    series = np.array([wind.wind_ned_mps] + [wind.advance() for _ in range(1000)])  # t = 0 … 1 s
    # THEN the physics steps from 0.5 s to before 0.7 s have it (the n-th advance drives the one
    # from (n − 1) ms), and only they
    on = np.abs(series[:, 1] - 4.0) < 1e-12
    assert np.flatnonzero(on).tolist() == list(range(501, 701))
    assert np.all(series[~on] == (3.0, 0.0, 0.0)) and np.all(series[on, 0] == 3.0)


def test_gust_steps_add_up_and_ride_on_the_gusts() -> None:
    gusty = WindConfig(mean_ned_mps=(2.0, 0.0, 0.0))
    stepped = WindConfig(mean_ned_mps=(2.0, 0.0, 0.0),
                         steps=(GustStep((1.0, 0.0, 0.0), 0.1), GustStep((0.5, 0.0, -1.0), 0.2, 0.1)))
    a, b = (Wind(c, np.random.default_rng(3), 0.001) for c in (gusty, stepped))
    difference = np.array([np.subtract(b.advance(), a.advance()) for _ in range(400)])
    assert difference[50] == pytest.approx((0.0, 0.0, 0.0))
    assert difference[150] == pytest.approx((1.0, 0.0, 0.0))
    assert difference[250] == pytest.approx((1.5, 0.0, -1.0))
    assert difference[350] == pytest.approx((1.0, 0.0, 0.0))


def test_the_plant_flies_in_the_gust_step_from_its_time() -> None:
    # GIVEN --gust-step 0,4,0@0.4 on a noiseless plant hovering without wind
    config = build_config(parse_args(["--no-noise", "--gust-step", "0,4,0@0.4"]))
    plant = Plant(config, airborne_at_hover(config.airframe, -20.0))
    c = hover_command(config.airframe)
    winds, east = [], []
    for _ in range(150):
        winds.append(plant.wind.wind_ned_mps)
        east.append(plant.state.vel_ned_mps[1])
        plant.frame()
        plant.advance((c,) * 4)
    # THEN the vehicle is pushed east from 0.4 s (frame 100) on, and not before
    assert winds[100] == (0.0, 0.0, 0.0) and winds[101] == (0.0, 4.0, 0.0) and winds[-1] == (0.0, 4.0, 0.0)
    assert east[100] == 0.0 and east[101] > 0.0 and east[-1] > 0.05


def test_a_payload_drop_at_t_changes_the_vertical_acceleration_at_t(dragless: Airframe) -> None:
    # GIVEN a plant hovering at the nominal mass, dropping 0.2 kg at 0.2 s
    config = PlantConfig(dragless, payload_changes=build_config(
        parse_args(["--payload-change=-0.2@0.2"])).payload_changes).noiseless()
    plant = Plant(config, airborne_at_hover(dragless, -20.0))
    c = hover_command(dragless)
    down_speeds = []
    for _ in range(100):
        down_speeds.append(plant.state.vel_ned_mps[2])
        plant.frame()
        plant.advance((c,) * 4)
    accel = np.diff(down_speeds) / 0.004  # per frame, m/s² down
    # THEN it holds still until 0.2 s (frame 50) and from then climbs at T / m' − g
    assert np.abs(accel[:50]) == pytest.approx(np.zeros(50), abs=1e-9)
    weight_n = dragless.mass_kg * GRAVITY_MPS2
    assert accel[50:] == pytest.approx(np.full(49, -(weight_n / 0.6 - GRAVITY_MPS2)), rel=1e-6)
    assert plant.model.airframe.mass_kg == pytest.approx(0.6)
    assert plant.model.airframe.inertia_kgm2 == pytest.approx(dragless.inertia_kgm2)


def test_payload_changes_add_up_in_time_order_on_the_true_mass(airframe: Airframe) -> None:
    config = build_config(parse_args(["--mass-scale", "1.1", "--payload-change", "0.3@2",
                                      "--payload-change=-0.1@1"]))
    plant = Plant(config)
    masses = []
    for _ in range(750):  # 3 s
        masses.append(plant.model.airframe.mass_kg)
        plant.frame()
        plant.advance((0.0,) * 4)
    # the physics of each frame from 1 s (frame 250) on flies 0.1 kg lighter, from 2 s on 0.2 kg heavier
    assert masses[250] == pytest.approx(0.88) and masses[251] == pytest.approx(0.78)
    assert masses[500] == pytest.approx(0.78) and masses[501] == pytest.approx(1.08) and len(set(masses)) == 3


def test_scenario_changes_lists_the_flags_given() -> None:
    args = parse_args(["--thrust-coeff-scale", "0.9", "--wind", "3,0,0", "--payload-change=-0.2@30"])
    changed = scenario_changes(args)
    assert len(changed) == 2 and changed[0] == "--thrust-coeff-scale 0.9"
    assert changed[1].startswith("--payload-change")
