"""The attitude MPC's prediction model: rotational + vertical dynamics about hover, motor lag included.

Linearised about hover, the quadrotor of eq (10) falls into four decoupled chains, one per input.
Each has three states and runs in deviation from a *trim*: the collective thrust the position loop
commands, and the torque ``ω × Jω`` that cancels the gyroscopic term at the current body rates::

    vertical  z (m, down)   w (m/s, down)   f  (m/s², achieved specific thrust, up)   ż = w, ẇ = −f
    roll      φ (rad)       p (rad/s)       αx (rad/s², achieved angular accel)       φ̇ = p, ṗ = αx
    pitch     θ (rad)       q (rad/s)       αy                                        θ̇ = q, q̇ = αy
    yaw       ψ (rad)       r (rad/s)       αz                                        ψ̇ = r, ṙ = αz

and the motor lag (first order on rotor speed, hence on ω² and on every wrench component to first
order about hover): ``ḟ = (u1 − f) / τ_m`` and ``α̇ = (u − α) / τ_m``. The inputs are eq (10)'s u1..u4
in acceleration units, ``u1 = T / m`` (m/s²) and ``u2..u4 = τ / J`` (rad/s², body FRD), so every
weight and bound means the same on any airframe. The angles are the rotation away from the attitude
at the start of the prediction, about the body axes (at level these are the roll, pitch and yaw
changes); to first order ``φ̇, θ̇, ψ̇ = p, q, r`` about any attitude, not only about level.

The chains are discretised exactly (zero-order hold on u) at the prediction step; the state is
ordered channel by channel (``z, w, f, φ, p, αx, θ, q, αy, ψ, r, αz``); the
discrete Riccati equation (:func:`terminal_weight`), the MPC's infinite-horizon terminal cost.
``wrench_per_share`` is eq (10) itself on the motor shares ``ω_i² / ω_max²`` (linear; its inverse
is the allocation's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from autopilot.control.allocation import wrench_from_commands
from flightkit.airframe import Airframe

CHANNELS = ("vertical", "roll", "pitch", "yaw")
"""The four chains, in state and input order."""

STATES = 3 * len(CHANNELS)
"""12 states: (position-like, rate-like, achieved input) per channel."""

INPUTS = len(CHANNELS)
"""4 inputs: u1 (m/s²), u2..u4 (rad/s²)."""


def state_index(channel: int, part: int) -> int:
    """Index in the state of ``part`` (0 angle / height, 1 rate / speed, 2 achieved input) of a channel."""
    return 3 * channel + part


@dataclass(frozen=True)
class AttitudeModel:
    """Discrete model ``x⁺ = a x + b u`` (deviations from trim) of one airframe at one prediction step."""

    dt_s: float
    motor_time_constant_s: float
    a: np.ndarray  # (12, 12)
    b: np.ndarray  # (12, 4)
    input_scale: np.ndarray  # (4,): mass (kg) and Jxx, Jyy, Jzz (kg m²): thrust N, torques N m = scale · u
    wrench_per_share: np.ndarray  # (4, 4): (thrust N, torques N m) = wrench_per_share @ (ω_i²/ω_max²)

    @classmethod
    def build(cls, airframe: Airframe, dt_s: float) -> AttitudeModel:
        """Exact ZOH discretisation at ``dt_s`` (s) with the airframe's motor lag, mass and inertia."""
        if not dt_s > 0.0:
            raise ValueError(f"prediction step must be positive, got {dt_s} s")
        tau_s = airframe.motor_time_constant_s
        a = np.zeros((STATES, STATES))
        b = np.zeros((STATES, INPUTS))
        for ch in range(INPUTS):
            sign = -1.0 if ch == 0 else 1.0  # more thrust accelerates up, i.e. −z (NED)
            chain = _discrete_chain(sign, tau_s, dt_s)
            i = state_index(ch, 0)
            a[i : i + 3, i : i + 3] = chain[:3, :3]
            b[i : i + 3, ch] = chain[:3, 3]
        scale = np.array(
            [airframe.mass_kg, airframe.inertia_xx_kgm2, airframe.inertia_yy_kgm2, airframe.inertia_zz_kgm2]
        )
        return cls(dt_s, tau_s, a, b, scale, _wrench_per_share(airframe))



def terminal_weight(
    a: np.ndarray, b: np.ndarray, state_weight: np.ndarray, input_weight: np.ndarray
) -> np.ndarray:
    """Riccati cost-to-go of ``x⁺ = a x + b u`` for a diagonal state weight (vector) and an input weight
    (matrix)."""
    p = scipy.linalg.solve_discrete_are(a, b, np.diag(state_weight), input_weight)
    return 0.5 * (p + p.T)


def _discrete_chain(sign: float, tau_s: float, dt_s: float) -> np.ndarray:
    """[[A_d, B_d]] (3×4) of ``ẋ0 = x1, ẋ1 = sign·x2, ẋ2 = (u − x2)/τ`` (τ = 0: the input acts at once)."""
    ac = np.zeros((4, 4))
    ac[0, 1] = 1.0
    if tau_s > 0.0:
        ac[1, 2] = sign
        ac[2, 2] = -1.0 / tau_s
        ac[2, 3] = 1.0 / tau_s
        return scipy.linalg.expm(ac * dt_s)[:3, :]
    ac[1, 3] = sign  # no lag state dynamics: x2 is then the input itself
    phi = scipy.linalg.expm(ac * dt_s)[:3, :]
    phi[2, :] = (0.0, 0.0, 0.0, 1.0)
    return phi


def _wrench_per_share(airframe: Airframe) -> np.ndarray:
    """Eq (10) as a matrix on the motor shares ω_i²/ω_max²: column i is motor i alone at full speed."""
    return np.column_stack([wrench_from_commands(np.sqrt(np.eye(4)[i]), airframe) for i in range(4)])
