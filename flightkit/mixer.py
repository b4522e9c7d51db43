"""Rotor speeds to body wrench: the paper's eq (10) with the arm length in roll and pitch, about the
centre of gravity.

The one definition: the plant's physics (:mod:`sitl.dynamics`) flies it, the autopilot's allocation
inverts it, and the ground station reads u1..u4 back from the motor commands with it.

"+" frame, body FRD: motor 1 front (+x), 2 right (+y), 3 back (-x), 4 left (-y); motors 1 and 3 turn
one way, 2 and 4 the other, so their reaction torques ``d·ω²`` act on yaw with opposite signs:

- thrust  u1 = b (ω1² + ω2² + ω3² + ω4²)             (N, along body -z)
- roll    u2 = l b (ω4² − ω2²) + c_y u1              (N m, about body +x)
- pitch   u3 = l b (ω1² − ω3²) − c_x u1              (N m, about body +y)
- yaw     u4 = d (−ω1² + ω2² − ω3² + ω4²)            (N m, about body +z)

``c = (c_x, c_y, c_z)`` is the centre of gravity's offset from the geometric centre of the rotors
(body FRD, m; ``--cg-offset``, zero by default): the thrusts, parallel to body z, then act on an arm
about the CoG, Σ (r_i − c) × (0, 0, −b ω_i²). Its down part c_z makes no torque (the thrusts are
parallel to it); the reaction torques are couples, the same about any point.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flightkit.airframe import Airframe
from flightkit.frames import Vec3

Wrench = tuple[float, float, float, float]
"""(thrust N, roll, pitch, yaw torques N m): eq (10)'s u1..u4, body FRD."""


@njit(cache=True)
def wrench(
    b: float, lb: float, d: float, cx: float, cy: float,
    w1_sq: float, w2_sq: float, w3_sq: float, w4_sq: float,
) -> Wrench:
    """Eq (10) with thrust coefficient ``b`` (N s²), arm × thrust coefficient ``lb`` (N m s²) and drag
    torque coefficient ``d`` (N m s²) of the four squared rotor speeds (rad²/s²), about a centre of
    gravity at (``cx``, ``cy``) m (body FRD) from the rotors' centre; compiled, as the plant's physics
    step calls it."""
    thrust = b * (w1_sq + w2_sq + w3_sq + w4_sq)
    return (thrust, lb * (w4_sq - w2_sq) + cy * thrust, lb * (w1_sq - w3_sq) - cx * thrust,
            d * (w2_sq + w4_sq - w1_sq - w3_sq))


class Mixer:
    """Eq (10) for one airframe: squared rotor speeds (rad²/s²) to (thrust N, roll, pitch, yaw N m)
    about the centre of gravity, ``cg_offset_frd_m`` from the rotors' geometric centre."""

    def __init__(self, airframe: Airframe, cg_offset_frd_m: Vec3 = (0.0, 0.0, 0.0)) -> None:
        self.thrust_coeff_n_s2 = airframe.thrust_coeff_n_s2
        self.arm_thrust_coeff_nm_s2 = airframe.arm_length_m * airframe.thrust_coeff_n_s2
        self.drag_torque_coeff_nm_s2 = airframe.drag_torque_coeff_nm_s2
        self.cg_offset_frd_m = cg_offset_frd_m
        self.rotor_speed_max_radps = airframe.rotor_speed_max_radps

    def wrench(self, w1_sq: float, w2_sq: float, w3_sq: float, w4_sq: float) -> Wrench:
        """(thrust_n, roll_nm, pitch_nm, yaw_nm) of the four squared rotor speeds."""
        cx, cy, _ = self.cg_offset_frd_m
        return wrench(
            self.thrust_coeff_n_s2, self.arm_thrust_coeff_nm_s2, self.drag_torque_coeff_nm_s2, cx, cy,
            w1_sq, w2_sq, w3_sq, w4_sq,
        )

    @property
    def matrix(self) -> np.ndarray:
        """The 4×4 matrix M with ``(u1, u2, u3, u4) = M @ (ω1², ω2², ω3², ω4²)``."""
        b, lb, d = self.thrust_coeff_n_s2, self.arm_thrust_coeff_nm_s2, self.drag_torque_coeff_nm_s2
        cx, cy, _ = self.cg_offset_frd_m
        return np.array(
            [
                [b, b, b, b],
                [cy * b, cy * b - lb, cy * b, cy * b + lb],
                [lb - cx * b, -cx * b, -lb - cx * b, -cx * b],
                [-d, d, -d, d],
            ]
        )

    def wrench_of_commands(self, commands: np.ndarray) -> np.ndarray:
        """Eq (10) of rotors at ``c_i · ω_max``: normalised motor commands (…, 4), motors 1–4, to
        (…, 4) thrust (N) and roll, pitch, yaw torques (N m)."""
        w_sq = (np.asarray(commands, dtype=float) * self.rotor_speed_max_radps) ** 2
        return w_sq @ self.matrix.T


def wrench_from_commands(commands: np.ndarray, airframe: Airframe) -> Wrench:
    """Eq (10) of the four normalised motor commands ``commands`` on ``airframe`` (one sample)."""
    thrust_n, roll_nm, pitch_nm, yaw_nm = Mixer(airframe).wrench_of_commands(commands).tolist()
    return thrust_n, roll_nm, pitch_nm, yaw_nm
