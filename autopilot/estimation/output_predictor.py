"""The output predictor: the position and velocity the vehicle flies on, without the EKF's correction steps.

Every fusion moves the filter's position and velocity in one step (each 10 Hz GPS fix by about 1 cm and
7 mm/s). A controller cannot follow a step (the vehicle needs a few tenths of a second to move), so each
one costs it tracking error and control activity for nothing physical. As PX4's EKF2 (EKF2_TAU_POS,
EKF2_TAU_VEL), the published state therefore moves with the filter between fusions and takes each
correction in gradually: it is the filter's state plus an offset (NED) that absorbs the opposite of
every correction and decays with a time constant. The position offset also integrates the velocity
offset, so the published position stays the integral of the published velocity. Resets of the filter
(first GPS fix, GPS lost for long) are not corrections: the offset is kept and the output jumps with
the filter at once, as EKF2 shifts its output by the reset delta.
"""

from __future__ import annotations

import math

import numpy as np


class OutputPredictor:
    """Offsets (published minus filter) of position (m) and velocity (m/s), NED; τ = 0 passes the filter's."""

    def __init__(self, tau_pos_s: float, tau_vel_s: float) -> None:
        self.tau_pos_s = tau_pos_s
        self.tau_vel_s = tau_vel_s
        self.pos_offset_m = np.zeros(3)
        self.vel_offset_mps = np.zeros(3)
        self._dt_s = -1.0  # the step the decay factors below are for (the IMU interval, nearly always)
        self._pos_decay = self._vel_decay = 1.0

    def absorb(self, pos_correction_m: np.ndarray, vel_correction_mps: np.ndarray) -> None:
        """The filter's state just moved by these corrections: keep the output where it was."""
        if self.tau_pos_s > 0.0:
            self.pos_offset_m -= pos_correction_m
        if self.tau_vel_s > 0.0:
            self.vel_offset_mps -= vel_correction_mps

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` pass: the position offset integrates the velocity offset, both decay."""
        if dt_s != self._dt_s:
            self._dt_s = dt_s
            self._pos_decay = math.exp(-dt_s / self.tau_pos_s) if self.tau_pos_s > 0.0 else 1.0
            self._vel_decay = math.exp(-dt_s / self.tau_vel_s) if self.tau_vel_s > 0.0 else 1.0
        if self.tau_pos_s > 0.0:
            self.pos_offset_m += self.vel_offset_mps * dt_s
            self.pos_offset_m *= self._pos_decay
        if self.tau_vel_s > 0.0:
            self.vel_offset_mps *= self._vel_decay
