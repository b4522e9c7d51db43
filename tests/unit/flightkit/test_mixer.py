"""Eq (10) mixing as the project's motor convention states it, arm length included: the one definition
the plant flies, the allocator inverts and the ground station reads the motors with."""

from __future__ import annotations

import numpy as np
import pytest

from flightkit.airframe import Airframe, load_airframe
from flightkit.mixer import Mixer, wrench_from_commands


@pytest.fixture
def airframe() -> Airframe:
    """The paper's airframe (Table 2)."""
    return load_airframe()


@pytest.mark.parametrize(
    ("motor", "signs"),
    [
        (1, (1, 0, 1, -1)),  # front: nose up, reaction yaw negative
        (2, (1, -1, 0, 1)),  # right: rolls left
        (3, (1, 0, -1, -1)),  # back: nose down
        (4, (1, 1, 0, 1)),  # left: rolls right
    ],
)
def test_each_motor_pushes_the_axis_its_position_says(airframe: Airframe, motor: int, signs: tuple) -> None:
    speeds_sq = [0.0, 0.0, 0.0, 0.0]
    speeds_sq[motor - 1] = 300.0**2
    wrench = Mixer(airframe).wrench(*speeds_sq)
    assert tuple(int(np.sign(v)) for v in wrench) == signs


def test_roll_and_pitch_torques_include_the_arm_length(airframe: Airframe) -> None:
    mixer = Mixer(airframe)
    b, arm, d = airframe.thrust_coeff_n_s2, airframe.arm_length_m, airframe.drag_torque_coeff_nm_s2
    w = (310.0**2, 290.0**2, 330.0**2, 305.0**2)
    thrust, roll, pitch, yaw = mixer.wrench(*w)
    assert thrust == pytest.approx(b * sum(w))
    assert roll == pytest.approx(arm * b * (w[3] - w[1]))
    assert pitch == pytest.approx(arm * b * (w[0] - w[2]))
    assert yaw == pytest.approx(d * (-w[0] + w[1] - w[2] + w[3]))


def test_matrix_agrees_with_wrench(airframe: Airframe) -> None:
    mixer = Mixer(airframe)
    w = np.array([1.1e5, 0.9e5, 1.3e5, 1.0e5])
    assert mixer.matrix @ w == pytest.approx(np.array(mixer.wrench(*w)))


def test_inverse_mixing_round_trips(airframe: Airframe) -> None:
    # GIVEN a wrench near hover WHEN it is allocated with the inverse of eq (10) and mixed again
    mixer = Mixer(airframe)
    rng = np.random.default_rng(3)
    for _ in range(20):
        wrench = np.array([7.85, *rng.normal(0.0, [0.2, 0.2, 0.01])])
        speeds_sq = np.linalg.solve(mixer.matrix, wrench)
        # THEN the same wrench comes back, from positive squared speeds
        assert np.all(speeds_sq > 0.0)
        assert np.array(mixer.wrench(*speeds_sq)) == pytest.approx(wrench, rel=1e-12, abs=1e-12)


def test_normalised_commands_give_the_wrench_of_their_rotor_speeds(airframe: Airframe) -> None:
    # GIVEN motor commands c_i (rotor speed c_i · ω_max), one row per sample
    commands = np.array([[0.70, 0.72, 0.69, 0.71], [0.05, 1.0, 0.05, 1.0]])
    w_sq = (commands * airframe.rotor_speed_max_radps) ** 2
    # THEN each row's wrench is eq (10) of those speeds, and one row alone is the same
    wrench = Mixer(airframe).wrench_of_commands(commands)
    assert wrench == pytest.approx(np.array([Mixer(airframe).wrench(*w) for w in w_sq]), rel=1e-12)
    assert wrench_from_commands(commands[0], airframe) == pytest.approx(tuple(wrench[0]), rel=1e-12)
