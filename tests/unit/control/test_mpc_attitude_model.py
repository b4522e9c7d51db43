"""The attitude MPC's model: exact discretisation with motor lag, signs, eq (10) and its Riccati cost."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control import AllocationConfig, ControlAllocator
from autopilot.control.mpc_attitude_model import AttitudeModel, state_index, terminal_weight
from autopilot.topics import TorqueThrustSetpoint
from flightkit.airframe import load_airframe

AF = load_airframe()
TAU = AF.motor_time_constant_s


def run(model: AttitudeModel, u: np.ndarray, steps: int) -> np.ndarray:
    x = np.zeros(12)
    for _ in range(steps):
        x = model.a @ x + model.b @ u
    return x


def test_a_held_input_gives_the_lagged_double_integrator_exactly() -> None:
    """Roll: α(t) = u (1 − e^(−t/τ)), p and φ its integrals; the discretisation is exact at any step."""
    u = 10.0  # rad/s² commanded
    for dt_s in (0.004, 0.008, 0.02):
        model = AttitudeModel.build(AF, dt_s)
        t = 12 * dt_s
        x = run(model, np.array([0.0, u, 0.0, 0.0]), 12)
        decay = math.exp(-t / TAU)
        assert x[state_index(1, 2)] == pytest.approx(u * (1.0 - decay), rel=1e-9)
        assert x[state_index(1, 1)] == pytest.approx(u * (t - TAU * (1.0 - decay)), rel=1e-9)
        angle = u * (t * t / 2 - TAU * t + TAU * TAU * (1.0 - decay))
        assert x[state_index(1, 0)] == pytest.approx(angle, rel=1e-9)
        assert np.count_nonzero(np.abs(x) > 1e-12) == 3  # the channels are decoupled about hover


def test_more_thrust_climbs_and_the_inputs_scale_by_mass_and_inertia() -> None:
    model = AttitudeModel.build(AF, 0.008)
    x = run(model, np.array([1.0, 0.0, 0.0, 0.0]), 10)
    assert x[state_index(0, 0)] < 0.0 and x[state_index(0, 1)] < 0.0  # NED: up is −z
    np.testing.assert_allclose(
        model.input_scale, [AF.mass_kg, AF.inertia_xx_kgm2, AF.inertia_yy_kgm2, AF.inertia_zz_kgm2]
    )


def test_the_motor_shares_are_what_the_allocator_commands() -> None:
    """Eq (10) on ω_i²/ω_max², inverted, matches the allocator wherever it needs no desaturation."""
    model = AttitudeModel.build(AF, 0.008)
    allocator = ControlAllocator(AllocationConfig(), AF)
    for wrench in ([7.8, 0.0, 0.0, 0.0], [8.5, 0.2, -0.1, 0.02], [6.0, -0.3, 0.25, -0.05]):
        shares = np.linalg.solve(model.wrench_per_share, wrench)
        commands = allocator.allocate(TorqueThrustSetpoint(0, np.array(wrench[1:]), wrench[0])).commands
        np.testing.assert_allclose(commands**2, shares, rtol=1e-9)


def test_the_terminal_weight_solves_the_riccati_equation_and_stabilises() -> None:
    model = AttitudeModel.build(AF, 0.008)
    q = np.tile([1.0, 0.1, 0.0], 4)
    r = np.diag([1e-2, 1e-3, 1e-3, 1e-2])
    a, b = model.a, model.b
    p = terminal_weight(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    np.testing.assert_allclose(p, np.diag(q) + a.T @ p @ a - a.T @ p @ b @ k, rtol=1e-8, atol=1e-10)
    assert np.abs(np.linalg.eigvals(a - b @ k)).max() < 1.0


def test_a_non_positive_step_is_refused() -> None:
    with pytest.raises(ValueError, match="prediction step"):
        AttitudeModel.build(AF, 0.0)


def test_without_motor_lag_the_input_acts_at_once() -> None:
    model = AttitudeModel.build(dataclasses.replace(AF, motor_time_constant_s=0.0), 0.01)
    x = run(model, np.array([0.0, 0.0, 2.0, 0.0]), 10)  # pitch: 2 rad/s² for 0.1 s
    assert x[state_index(2, 1)] == pytest.approx(0.2, rel=1e-12)
    assert x[state_index(2, 0)] == pytest.approx(0.01, rel=1e-12)
    assert x[state_index(2, 2)] == pytest.approx(2.0, rel=1e-12)  # the "achieved" input is the input
