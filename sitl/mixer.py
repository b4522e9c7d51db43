"""Rotor speeds to body wrench: the paper's eq (10) with the arm length in roll and pitch.

"+" frame, body FRD: motor 1 front (+x), 2 right (+y), 3 back (-x), 4 left (-y); motors 1 and 3 turn
one way, 2 and 4 the other, so their reaction torques ``d·ω²`` act on yaw with opposite signs:

- thrust  u1 = b (ω1² + ω2² + ω3² + ω4²)   (N, along body -z)
- roll    u2 = l b (ω4² − ω2²)             (N m, about body +x)
- pitch   u3 = l b (ω1² − ω3²)             (N m, about body +y)
- yaw     u4 = d (−ω1² + ω2² − ω3² + ω4²)  (N m, about body +z)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flightkit.airframe import Airframe

Wrench = tuple[float, float, float, float]
"""(thrust N, roll N m, pitch N m, yaw N m)."""


@njit(cache=True)
def wrench(b: float, lb: float, d: float, w1_sq: float, w2_sq: float, w3_sq: float, w4_sq: float) -> Wrench:
    """Eq (10) with thrust coefficient ``b`` (N s²), arm × thrust coefficient ``lb`` (N m s²) and drag
    torque coefficient ``d`` (N m s²) of the four squared rotor speeds (rad²/s²); compiled, as the
    plant's physics step calls it."""
    return (b * (w1_sq + w2_sq + w3_sq + w4_sq), lb * (w4_sq - w2_sq), lb * (w1_sq - w3_sq),
            d * (w2_sq + w4_sq - w1_sq - w3_sq))


class Mixer:
    """Eq (10) for one airframe: squared rotor speeds (rad²/s²) to (thrust N, roll, pitch, yaw N m)."""

    def __init__(self, airframe: Airframe) -> None:
        self.thrust_coeff_n_s2 = airframe.thrust_coeff_n_s2
        self.arm_thrust_coeff_nm_s2 = airframe.arm_length_m * airframe.thrust_coeff_n_s2
        self.drag_torque_coeff_nm_s2 = airframe.drag_torque_coeff_nm_s2

    def wrench(self, w1_sq: float, w2_sq: float, w3_sq: float, w4_sq: float) -> Wrench:
        """(thrust_n, roll_nm, pitch_nm, yaw_nm) of the four squared rotor speeds."""
        return wrench(
            self.thrust_coeff_n_s2, self.arm_thrust_coeff_nm_s2, self.drag_torque_coeff_nm_s2,
            w1_sq, w2_sq, w3_sq, w4_sq,
        )

    @property
    def matrix(self) -> np.ndarray:
        """The 4×4 matrix M with ``(u1, u2, u3, u4) = M @ (ω1², ω2², ω3², ω4²)``."""
        b, lb, d = self.thrust_coeff_n_s2, self.arm_thrust_coeff_nm_s2, self.drag_torque_coeff_nm_s2
        return np.array(
            [
                [b, b, b, b],
                [0.0, -lb, 0.0, lb],
                [lb, 0.0, -lb, 0.0],
                [-d, d, -d, d],
            ]
        )
