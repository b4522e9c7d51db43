"""The error-state model and the heading measurement against numerical Jacobians."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from autopilot.estimation.config import EkfConfig
from autopilot.estimation.errorstate import N_ERROR, ImuInterval, NominalState, process_noise
from autopilot.estimation.measurements import heading_innovation
from flightkit.frames import quat_from_euler, quat_to_rotmat
from tests.unit.estimation.simulation import PlantNoise

DT_S = 0.004


def _difference(true: NominalState, est: NominalState) -> np.ndarray:
    """δx = true ⊖ est in the filter's convention (R_true = Exp(δθ) R_est)."""
    rel = quat_to_rotmat(true.quat_wxyz) @ quat_to_rotmat(est.quat_wxyz).T
    dtheta = Rotation.from_matrix(rel).as_rotvec()
    return np.concatenate(
        [
            true.pos_ned_m - est.pos_ned_m,
            true.vel_ned_mps - est.vel_ned_mps,
            dtheta,
            true.gyro_bias_rps - est.gyro_bias_rps,
            true.accel_bias_mps2 - est.accel_bias_mps2,
            [true.baro_offset_m - est.baro_offset_m],
        ]
    )


def _nominal() -> NominalState:
    nominal = NominalState()
    nominal.pos_ned_m[:] = (1.0, -2.0, -5.0)
    nominal.vel_ned_mps[:] = (1.5, -0.5, 0.2)
    nominal.quat_wxyz[:] = quat_from_euler(0.2, -0.1, 1.0)
    nominal.gyro_bias_rps[:] = (0.01, -0.02, 0.005)
    nominal.accel_bias_mps2[:] = (0.1, 0.05, -0.1)
    return nominal


@pytest.mark.parametrize("steps", [1, 5])
def test_transition_matrix_matches_a_numerical_jacobian_of_the_propagation(steps: int) -> None:
    # GIVEN the strapdown run over one IMU step, or over the five of a 20 ms covariance interval
    gyro, accel = np.array([0.3, -0.2, 0.5]), np.array([1.0, -0.5, -10.5])
    base = _nominal()
    propagated = copy.deepcopy(base)
    interval = ImuInterval()
    for _ in range(steps):
        propagated.propagate(gyro, accel, DT_S)
        interval.add(propagated, DT_S)
    f_mat = np.eye(N_ERROR)
    interval.write_transition(f_mat)
    eps = 1e-6
    numerical = np.zeros((N_ERROR, N_ERROR))
    for j in range(N_ERROR):
        perturbed = copy.deepcopy(base)
        dx = np.zeros(N_ERROR)
        dx[j] = eps
        perturbed.inject(dx)
        for _ in range(steps):
            perturbed.propagate(gyro, accel, DT_S)
        numerical[:, j] = _difference(perturbed, propagated) / eps
    # THEN F matches it to the neglected third-order terms, every block (velocity ← gyro bias is
    # 1.7e-3 over 20 ms: second order, but larger than this tolerance)
    np.testing.assert_allclose(f_mat, numerical, atol=2e-5)


def test_process_noise_matches_the_per_sample_imu_noise_at_the_nominal_rate() -> None:
    cfg = EkfConfig()
    q = np.diag(process_noise(cfg, 1.0 / cfg.imu_rate_hz))
    dt = 1.0 / cfg.imu_rate_hz
    np.testing.assert_allclose(q[3:6], (cfg.accel_noise_mps2 * dt) ** 2)  # one sample's Δv noise
    np.testing.assert_allclose(q[6:9], (cfg.gyro_noise_rps * dt) ** 2)
    np.testing.assert_allclose(q[9:12], cfg.gyro_bias_rw**2 * dt)


def test_heading_innovation_is_zero_at_truth_and_matches_its_jacobian() -> None:
    plant = PlantNoise()
    rot_true = quat_to_rotmat(quat_from_euler(0.1, -0.2, 1.5))
    field_frd = rot_true.T @ plant.field_ned_gauss()
    at_truth = heading_innovation(rot_true, field_frd, plant.declination_deg, plant.inclination_deg, 0.005)
    assert at_truth is not None and abs(at_truth.innovation_rad) < 1e-12
    for axis in range(3):
        dtheta = np.zeros(3)
        dtheta[axis] = 1e-4
        rot_est = Rotation.from_rotvec(-dtheta).as_matrix() @ rot_true  # R_true = Exp(δθ) R_est
        hi = heading_innovation(rot_est, field_frd, plant.declination_deg, plant.inclination_deg, 0.005)
        assert hi is not None
        assert hi.innovation_rad == pytest.approx(float(hi.h_att @ dtheta), abs=2e-7)
    # σ_ψ = σ_m / horizontal field
    horizontal = float(np.hypot(*plant.field_ned_gauss()[:2]))
    assert at_truth.var_rad2 == pytest.approx((0.005 / horizontal) ** 2)


def test_heading_is_refused_for_a_vertical_field() -> None:
    assert heading_innovation(np.eye(3), np.array([0.0, 0.0, 0.5]), 3.2, 63.5, 0.005) is None
