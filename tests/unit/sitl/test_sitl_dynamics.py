"""Rigid-body physics: hover, free fall, drag, the sign of every axis, motor lag, invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, euler_from_quat, quat_from_euler, quat_to_rotmat
from flightkit.mixer import Mixer
from sitl.dynamics import PlantState, QuadrotorModel
from tests.unit.sitl.helpers import airborne_at_hover, hover_command, run


def test_hover_at_hover_speed_drifts_less_than_a_millimetre_in_10_s(airframe: Airframe) -> None:
    # GIVEN the vehicle airborne, level, every rotor at the hover speed, no wind
    model = QuadrotorModel(airframe)
    start = airborne_at_hover(airframe)
    c = hover_command(airframe)
    # WHEN 10 s pass at 1 kHz
    end = run(model, start, (c, c, c, c), 10.0)
    # THEN it has not moved
    assert math.dist(end.pos_ned_m, start.pos_ned_m) < 1e-3
    assert not end.on_ground


def test_free_fall_accelerates_at_g_and_feels_no_specific_force(dragless: Airframe) -> None:
    model = QuadrotorModel(dragless)
    start = PlantState(pos_ned_m=(0.0, 0.0, -100.0), on_ground=False)
    end = run(model, start, (0.0, 0.0, 0.0, 0.0), 1.0)
    assert end.vel_ned_mps[2] == pytest.approx(GRAVITY_MPS2, abs=1e-9)
    assert end.pos_ned_m[2] == pytest.approx(-100.0 + 0.5 * GRAVITY_MPS2, abs=1e-9)
    assert end.vel_ned_mps[:2] == (0.0, 0.0)
    assert model.specific_force_frd(end) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_linear_drag_gives_terminal_velocity_m_g_over_c(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    start = PlantState(pos_ned_m=(0.0, 0.0, -10_000.0), on_ground=False)
    end = run(model, start, (0.0, 0.0, 0.0, 0.0), 30.0, dt_s=0.004)
    expected = airframe.mass_kg * GRAVITY_MPS2 / airframe.drag_coeff_z_n_s_per_m
    assert end.vel_ned_mps[2] == pytest.approx(expected, rel=1e-3)
    # and the accelerometer then reads the drag force: -g along body z
    assert model.specific_force_frd(end)[2] == pytest.approx(-GRAVITY_MPS2, rel=1e-3)


def _after_pure_torque(airframe: Airframe, torque_frd_nm: tuple[float, float, float]) -> PlantState:
    """0.3 s from level rest with the rotors set (through the inverse of eq 10) to give weight-sized
    thrust and exactly ``torque_frd_nm``."""
    wrench = np.array([airframe.mass_kg * GRAVITY_MPS2, *torque_frd_nm])
    speeds = np.sqrt(np.linalg.solve(Mixer(airframe).matrix, wrench))
    commands = tuple(speeds / airframe.rotor_speed_max_radps)
    start = PlantState(pos_ned_m=(0.0, 0.0, -10.0), rotor_speeds_radps=tuple(speeds), on_ground=False)
    return run(QuadrotorModel(airframe), start, commands, 0.3)  # type: ignore[arg-type]


def test_left_motor_faster_rolls_right_and_moves_east(airframe: Airframe) -> None:
    # GIVEN hover WHEN a positive roll torque acts (motor 4, left, faster than motor 2, right)
    end = _after_pure_torque(airframe, (0.05, 0.0, 0.0))
    roll, pitch, yaw = euler_from_quat(np.array(end.quat_wxyz))
    # THEN the roll rate and angle are positive (right side down) and the thrust pulls east
    assert end.rates_frd_rps[0] > 0.1
    assert roll > 0.01
    assert end.vel_ned_mps[1] > 0.0
    assert abs(pitch) < 1e-9 and abs(yaw) < 1e-9


def test_front_motor_faster_pitches_nose_up_and_moves_south(airframe: Airframe) -> None:
    end = _after_pure_torque(airframe, (0.0, 0.05, 0.0))
    roll, pitch, yaw = euler_from_quat(np.array(end.quat_wxyz))
    assert end.rates_frd_rps[1] > 0.1
    assert pitch > 0.01
    assert end.vel_ned_mps[0] < 0.0
    assert abs(roll) < 1e-9 and abs(yaw) < 1e-9


def test_side_motors_faster_yaw_clockwise_seen_from_above(airframe: Airframe) -> None:
    end = _after_pure_torque(airframe, (0.0, 0.0, 0.01))
    roll, pitch, yaw = euler_from_quat(np.array(end.quat_wxyz))
    assert end.rates_frd_rps[2] > 0.0
    assert yaw > 0.0
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9
    assert math.dist(end.pos_ned_m, (0.0, 0.0, -10.0)) < 1e-3  # pure yaw: no translation


def test_thrust_acts_along_body_minus_z(dragless: Airframe) -> None:
    # GIVEN the vehicle rolled 30° right and pitched 10° up with every rotor at the hover speed
    model = QuadrotorModel(dragless)
    q = quat_from_euler(math.radians(30.0), math.radians(10.0), math.radians(40.0))
    w = dragless.hover_rotor_speed_radps
    start = PlantState((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), tuple(q), (0.0, 0.0, 0.0), (w, w, w, w), False)
    c = hover_command(dragless)
    # WHEN 10 ms pass
    end = run(model, start, (c, c, c, c), 0.01)
    # THEN the acceleration is gravity plus the weight-sized thrust along -z of the body
    thrust_ned = quat_to_rotmat(q) @ np.array([0.0, 0.0, -GRAVITY_MPS2])
    expected = thrust_ned + np.array([0.0, 0.0, GRAVITY_MPS2])
    assert np.array(end.vel_ned_mps) / 0.01 == pytest.approx(expected, abs=1e-6)


def test_gyroscopic_term_couples_a_spin_about_z_into_pitch(airframe: Airframe) -> None:
    # Euler's equation for Ix = Iy < Iz: dq/dt = (Iz - Ix) / Iy * r * p
    model = QuadrotorModel(airframe)
    start = PlantState(pos_ned_m=(0.0, 0.0, -10.0), rates_frd_rps=(1.0, 0.0, 10.0), on_ground=False)
    end = model.step(start, (0.0, 0.0, 0.0, 0.0), 1e-4)
    expected = (airframe.inertia_zz_kgm2 - airframe.inertia_xx_kgm2) / airframe.inertia_yy_kgm2 * 10.0
    assert end.rates_frd_rps[1] / 1e-4 == pytest.approx(expected, rel=1e-3)


def test_torque_free_body_conserves_energy_and_angular_momentum(airframe: Airframe) -> None:
    # GIVEN a full (non-diagonal) inertia tensor and a spin about no principal axis, rotors off
    inertia = np.array([[0.016, 0.002, -0.001], [0.002, 0.018, 0.0015], [-0.001, 0.0015, 0.03]])
    model = QuadrotorModel(airframe, inertia_kgm2=inertia)
    state = PlantState(pos_ned_m=(0.0, 0.0, -5000.0), rates_frd_rps=(3.0, -2.0, 5.0), on_ground=False)

    def energy_and_momentum(s: PlantState) -> tuple[float, np.ndarray]:
        w = np.array(s.rates_frd_rps)
        return 0.5 * w @ inertia @ w, quat_to_rotmat(np.array(s.quat_wxyz)) @ (inertia @ w)

    e0, h0 = energy_and_momentum(state)
    # WHEN it tumbles for 3 s
    state = run(model, state, (0.0, 0.0, 0.0, 0.0), 3.0)
    e1, h1 = energy_and_momentum(state)
    # THEN rotational energy and the angular momentum in NED are unchanged, and it did tumble
    assert e1 == pytest.approx(e0, rel=1e-7)
    assert h1 == pytest.approx(h0, rel=1e-7, abs=1e-9)
    assert not np.allclose(state.rates_frd_rps, (3.0, -2.0, 5.0), atol=0.1)


def test_quaternion_stays_unit_while_tumbling(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    state = PlantState(pos_ned_m=(0.0, 0.0, -5000.0), rates_frd_rps=(20.0, -15.0, 8.0), on_ground=False)
    for _ in range(5):
        state = run(model, state, (1.0, 0.0, 0.3, 0.6), 1.0)
        assert math.hypot(*state.quat_wxyz) == pytest.approx(1.0, abs=1e-12)


def test_motor_lag_is_first_order_with_the_airframe_time_constant(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    tau = airframe.motor_time_constant_s
    end = run(model, PlantState(), (1.0, 0.5, 0.0, 1.0), tau, dt_s=tau / 20)
    w_max = airframe.rotor_speed_max_radps
    rise = 1.0 - math.exp(-1.0)
    expected = (rise * w_max, rise * 0.5 * w_max, 0.0, rise * w_max)
    assert end.rotor_speeds_radps == pytest.approx(expected, rel=1e-12)


def test_commands_saturate_to_0_and_full_speed(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    start = airborne_at_hover(airframe, down_m=-1000.0)
    end = run(model, start, (1.7, -0.4, 1.0, 0.0), 1.0)
    w_max = airframe.rotor_speed_max_radps
    assert end.rotor_speeds_radps == pytest.approx((w_max, 0.0, w_max, 0.0), abs=1e-6)


def test_step_is_pure(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    start = airborne_at_hover(airframe)
    a = model.step(start, (0.9, 0.1, 0.5, 0.3), 0.001, (1.0, 2.0, 0.5))
    b = model.step(start, (0.9, 0.1, 0.5, 0.3), 0.001, (1.0, 2.0, 0.5))
    assert a == b
    assert start == airborne_at_hover(airframe)
