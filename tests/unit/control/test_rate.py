"""Body-rate PID → torque, anti-windup, and the inner loop (attitude P → rate PID → allocation) closed on a
rigid body."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import (
    AttitudeController,
    AttitudeRateCascade,
    ControlAllocator,
    InnerLoop,
    RateConfig,
    RateController,
)
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, RateThrustSetpoint
from flightkit.airframe import load_airframe
from flightkit.frames import euler_from_quat, quat_from_euler
from tests.unit.control.closed_loop import RotationalPlant

AF = load_airframe()
J = np.array([AF.inertia_xx_kgm2, AF.inertia_yy_kgm2, AF.inertia_zz_kgm2])


def step(ctrl: RateController, w, sp, t_us: int = 0, integrate: bool = True):
    st = EstimatedState(time_us=t_us, rates_frd_rps=np.asarray(w, dtype=float))
    return ctrl.update(st, RateThrustSetpoint(t_us, np.asarray(sp, dtype=float), 7.0), integrate=integrate)


def test_torque_is_inertia_times_p_error_plus_gyroscopic_term() -> None:
    cfg = RateConfig()
    ctrl = RateController(cfg, AF)
    w = np.array([0.3, -0.2, 0.5])
    sp = np.array([1.0, 0.5, 0.0])
    out = step(ctrl, w, sp)
    kp = np.array([cfg.roll_p, cfg.pitch_p, cfg.yaw_p])
    expected = J * kp * (sp - w) + np.cross(w, J * w)
    np.testing.assert_allclose(out.torque_frd_nm, expected, rtol=1e-12)
    assert out.thrust_n == 7.0


def test_integrator_is_clamped_to_its_limit() -> None:
    cfg = RateConfig()
    ctrl = RateController(cfg, AF)
    for i in range(2000):
        step(ctrl, [0, 0, 0], [0.5, -0.5, 0.5], t_us=i * 4000)
    np.testing.assert_allclose(ctrl.integrator_rps2, [cfg.roll_int_lim, -cfg.pitch_int_lim, cfg.yaw_int_lim])


def test_saturation_reported_by_the_allocator_stops_integration_in_that_direction() -> None:
    ctrl = RateController(airframe=AF)
    ctrl.set_saturation((True, False, False), (False, True, False))
    for i in range(50):
        step(ctrl, [0, 0, 0], [0.5, -0.5, 0.5], t_us=i * 4000)
    roll_i, pitch_i, yaw_i = ctrl.integrator_rps2
    assert roll_i == 0.0 and pitch_i == 0.0 and yaw_i > 0.0
    for i in range(50, 60):  # the opposite direction still integrates
        step(ctrl, [0, 0, 0], [-0.5, 0.5, 0.5], t_us=i * 4000)
    assert ctrl.integrator_rps2[0] < 0.0 and ctrl.integrator_rps2[1] > 0.0


def test_integrate_false_freezes_the_integrators() -> None:
    ctrl = RateController(airframe=AF)
    for i in range(50):
        step(ctrl, [0, 0, 0], [0.5, 0.5, 0.5], t_us=i * 4000, integrate=False)
    assert ctrl.integrator_rps2 == (0.0, 0.0, 0.0)


def test_d_term_opposes_angular_acceleration() -> None:
    ctrl = RateController(airframe=AF)
    step(ctrl, [0, 0, 0], [0, 0, 0], t_us=0)
    out = step(ctrl, [0.2, 0, 0], [0.2, 0, 0], t_us=4000)  # no error, but the rate is rising
    assert out.torque_frd_nm[0] < 0.0


@pytest.mark.parametrize("bad", ["rates", "setpoint"])
def test_nan_input_gives_finite_torque(bad) -> None:
    ctrl = RateController(airframe=AF)
    w, sp = [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]
    if bad == "rates":
        w = [np.nan, 0.0, 0.0]
    else:
        sp = [0.0, np.inf, 0.0]
    out = step(ctrl, w, sp)
    assert np.isfinite(out.torque_frd_nm).all() and not ctrl.last_update_valid
    assert all(math.isfinite(v) for v in ctrl.integrator_rps2)


def _fly_attitude(
    target_rpy: tuple[float, float, float], duration_s: float
) -> tuple[RotationalPlant, np.ndarray]:
    plant = RotationalPlant(AF)
    loop = InnerLoop(
        AttitudeRateCascade(AttitudeController(), RateController(airframe=AF)), ControlAllocator(airframe=AF)
    )
    sp = AttitudeThrustSetpoint(0, quat_from_euler(*target_rpy), AF.mass_kg * 9.80665)
    hist = []
    for i in range(round(duration_s * 250)):
        out = loop.update(plant.state(i * 4000), sp)
        assert all(0.0 <= c <= 1.0 for c in out.motors)
        assert out.torque_sp.rates_frd_rps is not None  # the rate setpoint the torque is for
        plant.step(np.array(out.motors), 0.004)
        hist.append(np.degrees(euler_from_quat(plant.quat)))
    return plant, np.array(hist)


def test_inner_loop_tracks_a_tilt_step_on_a_rigid_body() -> None:
    """Attitude P → rate PID → allocation → motors → rigid body: a 15° roll step reaches 90 % in < 0.45 s
    (≈ first order at MC_ROLL_P = 6.5/s plus the rate loop and motors) with < 5 % overshoot."""
    _, hist = _fly_attitude((math.radians(15), 0.0, 0.0), 1.5)
    t90 = np.argmax(hist[:, 0] >= 13.5) * 0.004
    assert t90 < 0.45
    assert hist[:, 0].max() < 15 * 1.05
    assert abs(hist[-1, 0] - 15.0) < 0.2 and np.abs(hist[:, 1:]).max() < 0.5


def test_inner_loop_reaches_a_combined_tilt_and_yaw_setpoint() -> None:
    target = (math.radians(15), math.radians(10), math.radians(30))
    plant, _ = _fly_attitude(target, 3.0)
    np.testing.assert_allclose(np.degrees(euler_from_quat(plant.quat)), np.degrees(target), atol=0.5)
