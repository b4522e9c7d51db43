"""Control allocation: inverse of eq (10), desaturation priorities, NaN safety."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.control import AllocationConfig, ControlAllocator, wrench_from_commands
from autopilot.topics import TorqueThrustSetpoint
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2

AF = load_airframe()
HOVER_N = AF.mass_kg * GRAVITY_MPS2


def allocate(thrust_n, torque, cfg: AllocationConfig | None = None):
    return ControlAllocator(cfg, AF).allocate(
        TorqueThrustSetpoint(0, np.asarray(torque, dtype=float), thrust_n)
    )


def test_hover_gives_equal_commands_at_hover_speed() -> None:
    res = allocate(HOVER_N, [0, 0, 0])
    np.testing.assert_allclose(res.commands, AF.hover_rotor_speed_radps / AF.rotor_speed_max_radps)
    assert not any(res.saturation_positive + res.saturation_negative) and not res.thrust_changed


def test_round_trip_through_eq10_for_feasible_wrenches() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        thrust = rng.uniform(4.0, 11.0)
        torque = rng.uniform([-0.3, -0.3, -0.03], [0.3, 0.3, 0.03])
        res = allocate(thrust, torque)
        assert not res.thrust_changed and not any(res.saturation_positive + res.saturation_negative)
        np.testing.assert_allclose(
            wrench_from_commands(res.commands, AF), [thrust, *torque], rtol=1e-9, atol=1e-12
        )


@pytest.mark.parametrize("axis, motor_up, motor_down", [(0, 3, 1), (1, 0, 2)])
def test_positive_roll_and_pitch_speed_up_the_right_motors(axis, motor_up, motor_down) -> None:
    torque = [0.0, 0.0, 0.0]
    torque[axis] = 0.2
    c = allocate(HOVER_N, torque).commands
    assert c[motor_up] > c[motor_down]


def test_yaw_is_given_up_first() -> None:
    """GIVEN thrust + roll leaving little headroom and a big yaw demand THEN thrust and roll are exact,
    only yaw is reduced, and yaw saturation is flagged."""
    thrust, roll, yaw = 10.0, 0.6, 0.2
    res = allocate(thrust, [roll, 0.0, yaw])
    t, r, p, y = wrench_from_commands(res.commands, AF)
    assert t == pytest.approx(thrust) and r == pytest.approx(roll) and p == pytest.approx(0.0, abs=1e-12)
    assert 0.0 <= y < yaw
    assert res.saturation_positive == (False, False, True)
    assert res.commands.max() <= 1.0


def test_roll_pitch_kept_by_moving_thrust_at_the_limits() -> None:
    for thrust in (1.0, 15.0):  # near idle and near full thrust
        res = allocate(thrust, [0.0, 0.5, 0.0])
        t, _, p, _ = wrench_from_commands(res.commands, AF)
        assert p == pytest.approx(0.5)
        assert res.thrust_changed and t != pytest.approx(thrust)


def test_impossible_roll_is_scaled_and_flagged() -> None:
    res = allocate(HOVER_N, [-5.0, 0.0, 0.0])
    _, r, _, _ = wrench_from_commands(res.commands, AF)
    assert -5.0 < r < 0.0
    assert res.saturation_negative[0] and not res.saturation_positive[0]
    assert ((res.commands >= 0.0) & (res.commands <= 1.0)).all()


def test_commands_stay_in_range_for_any_input() -> None:
    rng = np.random.default_rng(9)
    cfg = AllocationConfig(cmd_min=0.1, cmd_max=0.95)
    for _ in range(500):
        res = allocate(rng.uniform(-5, 40), rng.uniform(-3, 3, 3), cfg)
        assert ((res.commands >= 0.1 - 1e-12) & (res.commands <= 0.95 + 1e-12)).all()


def test_nan_thrust_gives_idle_and_a_flag() -> None:
    res = allocate(math.nan, [0.1, 0.0, 0.0])
    assert res.nan_input
    np.testing.assert_allclose(res.commands, AllocationConfig().cmd_min)


def test_nan_torque_axis_counts_as_zero() -> None:
    res = allocate(HOVER_N, [np.nan, 0.1, np.inf])
    assert res.nan_input and np.isfinite(res.commands).all()
    t, r, p, y = wrench_from_commands(res.commands, AF)
    assert t == pytest.approx(HOVER_N) and r == pytest.approx(0.0, abs=1e-12) and p == pytest.approx(0.1)
    assert y == pytest.approx(0.0, abs=1e-12)
