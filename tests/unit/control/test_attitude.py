"""PX4-style quaternion attitude P controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import AttitudeConfig, AttitudeController
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState
from flightkit.frames import quat_from_euler


def rates(ctrl: AttitudeController, q, qd, thrust_n: float = 7.0) -> np.ndarray:
    sp = AttitudeThrustSetpoint(time_us=0, quat_wxyz=np.asarray(qd, dtype=float), thrust_n=thrust_n)
    out = ctrl.update(EstimatedState(time_us=0, quat_wxyz=np.asarray(q, dtype=float)), sp)
    assert out.thrust_n == thrust_n
    return out.rates_frd_rps


def test_no_error_gives_zero_rates() -> None:
    q = quat_from_euler(0.1, -0.2, 1.0)
    np.testing.assert_allclose(rates(AttitudeController(), q, q), 0.0, atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1])
def test_small_tilt_error_gives_p_times_error(axis) -> None:
    err = [0.0, 0.0, 0.0]
    err[axis] = 0.05
    r = rates(AttitudeController(), [1, 0, 0, 0], quat_from_euler(*err))
    expected = np.zeros(3)
    expected[axis] = 6.5 * 2 * math.sin(0.025)
    np.testing.assert_allclose(r, expected, atol=1e-9)


def test_yaw_error_is_corrected_at_the_yaw_gain() -> None:
    """PX4 divides the yaw gain by the yaw weight, so a pure small yaw error gets ≈ MC_YAW_P · error."""
    r = rates(AttitudeController(), [1, 0, 0, 0], quat_from_euler(0.0, 0.0, 0.05))
    assert r[2] == pytest.approx(2.8 * 0.05, rel=2e-3)
    np.testing.assert_allclose(r[:2], 0.0, atol=1e-12)


def test_tilt_has_priority_over_yaw() -> None:
    """With a tilt and a large yaw error together, the thrust axis is still corrected at the full
    roll/pitch gain (the desired tilt seen from the current heading); yaw gets its weighted share."""
    ctrl = AttitudeController()
    tilt_only = rates(ctrl, [1, 0, 0, 0], quat_from_euler(0.1, 0.0, 0.0))
    both = rates(ctrl, [1, 0, 0, 0], quat_from_euler(0.1, 0.0, 1.5))
    assert np.linalg.norm(both[:2]) == pytest.approx(np.linalg.norm(tilt_only[:2]), rel=0.05)
    assert 0.0 < both[2] < 2.8 * 1.5


def test_rates_are_limited() -> None:
    cfg = AttitudeConfig(rollrate_max_dps=100.0, pitchrate_max_dps=90.0, yawrate_max_dps=50.0)
    r = rates(AttitudeController(cfg), [1, 0, 0, 0], quat_from_euler(1.0, -1.0, 2.5))
    assert abs(r[0]) <= math.radians(100.0) + 1e-12
    assert abs(r[1]) <= math.radians(90.0) + 1e-12
    assert abs(r[2]) <= math.radians(50.0) + 1e-12
    assert abs(r[1]) == pytest.approx(math.radians(90.0))


def test_antipodal_quaternions_are_the_same_attitude() -> None:
    q = quat_from_euler(0.2, 0.1, -0.4)
    np.testing.assert_allclose(rates(AttitudeController(), q, -q), 0.0, atol=1e-9)


def test_upside_down_setpoint_gives_finite_rates() -> None:
    r = rates(AttitudeController(), [1, 0, 0, 0], [0, 1, 0, 0])
    assert np.isfinite(r).all() and np.abs(r).max() > 1.0


@pytest.mark.parametrize("which", ["state", "setpoint"])
def test_nan_attitude_gives_zero_rates_and_keeps_thrust(which) -> None:
    ctrl = AttitudeController()
    good = np.array([1.0, 0.0, 0.0, 0.0])
    bad = np.array([np.nan, 0.0, 0.0, 0.0])
    q, qd = (bad, good) if which == "state" else (good, bad)
    np.testing.assert_allclose(rates(ctrl, q, qd), 0.0)
    assert not ctrl.last_update_valid


def test_nan_thrust_keeps_the_last_valid_thrust() -> None:
    ctrl = AttitudeController()
    rates(ctrl, [1, 0, 0, 0], [1, 0, 0, 0], thrust_n=6.0)
    sp = AttitudeThrustSetpoint(time_us=0, quat_wxyz=np.array([1.0, 0, 0, 0]), thrust_n=math.nan)
    out = ctrl.update(EstimatedState(time_us=0), sp)
    assert out.thrust_n == 6.0 and not ctrl.last_update_valid
