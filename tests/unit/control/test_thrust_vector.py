"""Acceleration + yaw → attitude and thrust (eq 17–18 as PX4's thrust vector), with its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import ThrustVector, ThrustVectorConfig
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2, euler_from_quat, quat_to_rotmat

AF = load_airframe()


def produced_acc(sp) -> np.ndarray:
    """What the setpoint's attitude and thrust would accelerate the nominal airframe at (NED)."""
    return -sp.thrust_n / AF.mass_kg * quat_to_rotmat(sp.quat_wxyz)[:, 2] + np.array([0, 0, GRAVITY_MPS2])


def tilt_deg(sp) -> float:
    return math.degrees(math.acos(quat_to_rotmat(sp.quat_wxyz)[2, 2]))


def test_hover_is_level_at_hover_thrust() -> None:
    sp = ThrustVector(ThrustVectorConfig(), AF).setpoint(7, 0.0, 0.0, 0.0, 0.0)
    assert sp.time_us == 7
    np.testing.assert_allclose(sp.quat_wxyz, [1, 0, 0, 0], atol=1e-12)
    assert sp.thrust_n == pytest.approx(AF.mass_kg * GRAVITY_MPS2)
    np.testing.assert_allclose(sp.acc_cmd_ned_mps2, 0.0, atol=1e-12)


@pytest.mark.parametrize("acc", [(2.0, 0.0, 0.0), (0.0, -3.0, 0.0), (1.5, 1.0, -2.0), (-1.0, 2.0, 3.0)])
@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_feasible_acceleration_is_produced_exactly_at_the_requested_yaw(acc, yaw) -> None:
    sp = ThrustVector(ThrustVectorConfig(), AF).setpoint(0, *acc, yaw)
    np.testing.assert_allclose(produced_acc(sp), acc, atol=1e-9)
    np.testing.assert_allclose(sp.acc_cmd_ned_mps2, acc, atol=1e-9)
    assert euler_from_quat(sp.quat_wxyz)[2] == pytest.approx(yaw)


def test_forward_acceleration_pitches_nose_down() -> None:
    sp = ThrustVector(ThrustVectorConfig(), AF).setpoint(0, 2.0, 0.0, 0.0, 0.0)
    roll, pitch, _ = euler_from_quat(sp.quat_wxyz)
    assert pitch < 0.0 and roll == pytest.approx(0.0, abs=1e-12)
    assert math.tan(-pitch) == pytest.approx(2.0 / GRAVITY_MPS2)


def test_tilt_limit_holds_and_keeps_the_vertical_component() -> None:
    """GIVEN a horizontal demand far beyond 35° WHEN mapped THEN tilt is 35° and altitude is still held."""
    tv = ThrustVector(ThrustVectorConfig(tilt_max_deg=35.0), AF)
    sp = tv.setpoint(0, 20.0, 10.0, 0.0, 0.0)
    assert tilt_deg(sp) == pytest.approx(35.0, abs=1e-6)
    acc = produced_acc(sp)
    assert acc[2] == pytest.approx(0.0, abs=1e-9)
    assert math.atan2(acc[1], acc[0]) == pytest.approx(math.atan2(10.0, 20.0))
    np.testing.assert_allclose(sp.acc_cmd_ned_mps2, acc, atol=1e-9)


def test_thrust_saturates_at_max_with_vertical_priority_and_margin() -> None:
    """GIVEN a climb demand beyond max thrust WHEN mapped THEN |T| = max, vertical gets all but the
    horizontal demand (up to the margin), and the horizontal demand is kept."""
    cfg = ThrustVectorConfig()
    t_max = cfg.thr_max * AF.max_thrust_n
    tv = ThrustVector(cfg, AF)
    for ax in (3.0, 12.0):
        sp = tv.setpoint(0, ax, 0.0, -30.0, 0.0)
        assert sp.thrust_n == pytest.approx(t_max)
        acc = produced_acc(sp)
        fh_kept = min(AF.mass_kg * ax, cfg.thr_xy_margin * AF.max_thrust_n)
        assert AF.mass_kg * (GRAVITY_MPS2 - acc[2]) == pytest.approx(math.sqrt(t_max**2 - fh_kept**2))
        assert AF.mass_kg * acc[0] == pytest.approx(fh_kept)


def test_large_downward_demand_gives_minimum_thrust_level() -> None:
    cfg = ThrustVectorConfig()
    sp = ThrustVector(cfg, AF).setpoint(0, 0.0, 0.0, 50.0, 0.3)
    assert sp.thrust_n == pytest.approx(cfg.thr_min * AF.max_thrust_n)
    assert tilt_deg(sp) == pytest.approx(0.0, abs=1e-6)
    assert np.isfinite(sp.quat_wxyz).all()


def test_limits_are_feasible_on_each_axis_and_up_with_full_tilt() -> None:
    tv = ThrustVector(ThrustVectorConfig(), AF)
    lim = tv.limits()
    assert lim.horizontal_mps2 == pytest.approx(GRAVITY_MPS2 * math.tan(math.radians(35.0)))
    corners = [(h, 0.0, 0.0) for h in (-lim.horizontal_mps2, lim.horizontal_mps2)]
    corners += [(0.0, 0.0, lim.down_max_mps2), (lim.horizontal_mps2, 0.0, -lim.up_max_mps2)]
    for acc in corners:
        np.testing.assert_allclose(produced_acc(tv.setpoint(0, *acc, 0.0)), acc, atol=1e-6)
