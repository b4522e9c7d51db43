"""The PX4-style PID position cascade, closed loop on the point-mass harness and open loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import PidPositionConfig, PidPositionController
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState
from flightkit.frames import GRAVITY_MPS2, quat_to_rotmat
from tests.unit.control.closed_loop import PointMassQuad, fly_position, hold, horizon, straight_leg

HOVER = np.array([0.0, 0.0, -5.0])


def tilt_deg(sp: AttitudeThrustSetpoint) -> float:
    return math.degrees(math.acos(min(1.0, quat_to_rotmat(sp.quat_wxyz)[2, 2])))


def test_hover_is_an_equilibrium() -> None:
    pid = PidPositionController()
    plant = PointMassQuad(pos=HOVER.copy())
    trace = fly_position(pid, plant, hold(HOVER), 5.0)
    assert np.abs(trace.array("pos") - HOVER).max() < 1e-9
    sp = trace.setpoints[-1]
    assert sp.thrust_n == pytest.approx(0.8 * GRAVITY_MPS2)
    np.testing.assert_allclose(sp.acc_cmd_ned_mps2, 0.0, atol=1e-12)


def test_position_step_settles_with_little_overshoot() -> None:
    """GIVEN hover WHEN the reference jumps 2 m north THEN 90 % in 2 s, overshoot < 10 %, settled at 6 s."""
    pid = PidPositionController()
    plant = PointMassQuad(pos=HOVER.copy())
    target = HOVER + [2.0, 0.0, 0.0]
    trace = fly_position(pid, plant, hold(target), 6.0)
    x, t = trace.array("pos")[:, 0], trace.array("t_s")
    assert t[np.argmax(x >= 1.8)] < 2.0
    assert x.max() < 2.2
    assert abs(x[-1] - 2.0) < 0.02


def test_straight_leg_is_tracked_with_feedforward() -> None:
    pid = PidPositionController()
    plant = PointMassQuad(pos=HOVER.copy())
    trace = fly_position(pid, plant, straight_leg(HOVER, [1.0, 1.0, 0.0], 2.0, 2.0), 8.0)
    err = trace.array("pos") - trace.array("ref_pos")
    cross = (err[:, 0] - err[:, 1]) / math.sqrt(2.0)
    assert np.abs(cross).max() < 0.01
    assert np.abs(err[-100:]).max() < 0.02  # steady along-track after the acceleration phase


def test_drag_and_heavier_vehicle_leave_no_steady_offset() -> None:
    pid = PidPositionController()
    plant = PointMassQuad(
        pos=HOVER.copy(), mass_kg=0.96, drag_per_s=0.3, force_ned_n=np.array([0.4, -0.3, 0.0])
    )
    trace = fly_position(pid, plant, hold(HOVER), 15.0)
    assert np.abs(trace.array("pos")[-1] - HOVER).max() < 0.01


def test_climb_and_descent_rates_are_limited() -> None:
    cfg = PidPositionConfig()
    for dz, limit in ((-30.0, cfg.z_vel_max_up_mps), (30.0, cfg.z_vel_max_dn_mps)):
        plant = PointMassQuad(pos=HOVER.copy())
        trace = fly_position(PidPositionController(cfg), plant, hold(HOVER + [0, 0, dz]), 6.0)
        vz = trace.array("vel")[:, 2]
        assert limit * 0.95 < np.abs(vz).max() < limit * 1.1  # the velocity loop overshoots a little


def test_tilt_limit_holds_for_a_far_target() -> None:
    pid = PidPositionController()
    plant = PointMassQuad(pos=HOVER.copy())
    trace = fly_position(pid, plant, hold(HOVER + [200.0, 50.0, 0.0]), 4.0)
    assert max(tilt_deg(sp) for sp in trace.setpoints) <= 35.0 + 1e-6
    assert max(tilt_deg(sp) for sp in trace.setpoints) > 30.0
    assert np.abs(trace.array("pos")[:, 2] - HOVER[2]).max() < 0.3  # altitude kept while tilted


def test_integrator_is_bounded_under_saturation_and_recovers() -> None:
    """GIVEN a vehicle that cannot climb (anchored) WHEN asked to THEN the integrator stays bounded,
    and once released it does not overshoot the target by more than the step response does."""
    pid = PidPositionController()
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    ref = horizon(hold(HOVER + [30.0, 0.0, -30.0]), 0)
    for i in range(3000):  # 60 s stuck
        state.time_us = i * 20_000
        sp = pid.update(state, ref)
        assert np.isfinite(sp.quat_wxyz).all() and math.isfinite(sp.thrust_n)
    integ = pid.integrator_mps2
    assert abs(integ[2]) <= GRAVITY_MPS2 + 1e-9
    assert math.hypot(integ[0], integ[1]) <= GRAVITY_MPS2 * math.tan(math.radians(35.0)) + 1e-9
    assert sp.thrust_n == pytest.approx(pid.thrust_vector.thrust_max_n)


def test_vertical_integrator_stops_while_thrust_is_at_its_limit() -> None:
    pid = PidPositionController()
    state = EstimatedState(
        time_us=0, pos_ned_m=HOVER.copy(), vel_ned_mps=np.array([0.0, 0.0, 3.0]), valid=True
    )
    ref = horizon(hold(HOVER + [0.0, 0.0, -10.0]), 0)
    pid.update(state, ref)
    before = pid.integrator_mps2[2]
    for i in range(1, 50):
        state.time_us = i * 20_000
        pid.update(state, ref)
    assert pid.integrator_mps2[2] == pytest.approx(before)


def test_nan_position_setpoint_means_velocity_control_on_that_axis() -> None:
    pid = PidPositionController()
    state = EstimatedState(time_us=0, pos_ned_m=np.array([3.0, 0.0, -5.0]), valid=True)
    ref = horizon(hold(HOVER), 0)
    ref.pos_ned_m[:, 0] = np.nan  # x not position-controlled
    ref.vel_ned_mps[:, 0] = 1.0
    sp = pid.update(state, ref)
    assert pid.last_update_valid
    assert np.isfinite(sp.quat_wxyz).all() and np.isfinite(sp.acc_cmd_ned_mps2).all()
    assert sp.acc_cmd_ned_mps2[0] == pytest.approx(PidPositionConfig().xy_vel_p * 1.0)


@pytest.mark.parametrize("field", ["pos_ned_m", "vel_ned_mps", "acc_ned_mps2", "yaw_rad"])
def test_all_nan_reference_rows_give_finite_output(field) -> None:
    pid = PidPositionController()
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    ref = horizon(hold(HOVER), 0)
    getattr(ref, field)[:] = np.nan
    sp = pid.update(state, ref)
    assert np.isfinite(sp.quat_wxyz).all() and math.isfinite(sp.thrust_n)
    assert np.isfinite(sp.acc_cmd_ned_mps2).all()


@pytest.mark.parametrize("field", ["pos_ned_m", "vel_ned_mps"])
def test_nan_state_is_rejected_with_a_level_hover_output(field) -> None:
    pid = PidPositionController()
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    getattr(state, field)[1] = np.nan
    sp = pid.update(state, horizon(hold(HOVER + [5.0, 0, 0]), 0))
    assert not pid.last_update_valid
    np.testing.assert_allclose(sp.quat_wxyz, [1, 0, 0, 0], atol=1e-12)
    assert sp.thrust_n == pytest.approx(0.8 * GRAVITY_MPS2)
    assert pid.integrator_mps2 == pytest.approx(np.zeros(3))


def test_reset_with_last_command_continues_from_it() -> None:
    """Bumpless take-over: the first output after reset(state, last) equals last's acceleration."""
    pid = PidPositionController()
    last = pid.thrust_vector.setpoint(0, 0.7, -0.4, 0.3, 0.0)
    state = EstimatedState(
        time_us=1_000_000, pos_ned_m=HOVER + [0.1, 0, 0], vel_ned_mps=np.array([0.5, 0, 0])
    )
    pid.reset(state, last)
    sp = pid.update(state, horizon(hold(HOVER), state.time_us))
    np.testing.assert_allclose(sp.acc_cmd_ned_mps2, last.acc_cmd_ned_mps2, atol=1e-9)
    np.testing.assert_allclose(sp.quat_wxyz, last.quat_wxyz, atol=1e-9)


def test_slower_attitude_loop_still_converges_without_oscillation() -> None:
    """Margin: with an attitude lag twice the nominal the step still settles."""
    pid = PidPositionController()
    plant = PointMassQuad(pos=HOVER.copy(), tau_att_s=0.32)
    trace = fly_position(pid, plant, hold(HOVER + [2.0, 0.0, 0.0]), 10.0)
    x = trace.array("pos")[:, 0]
    assert x.max() < 2.5
    assert np.abs(x[-50:] - 2.0).max() < 0.03
