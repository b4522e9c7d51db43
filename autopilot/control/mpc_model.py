"""The MPC's prediction model: one translational axis, linearised about hover, with the inner loop in it.

Per axis (NED, m, m/s, m/s²)::

    ṗ = v
    v̇ = a − k v + d          k = drag / mass (nominal airframe), d = constant disturbance (estimated)
    ȧ = (u − a) / τ          a = acceleration the inner loop achieves, u = commanded acceleration

discretised exactly (zero-order hold on u and d) at the MPC step. The augmented, Δu form of the paper's
eq (14–15) adds the previous input to the state, ``z = [p, v, a, u_prev]``, with the increment ``Δu``
as decision variable: ``z⁺ = A z + B Δu + E d``. ``terminal_weight`` solves the discrete Riccati
equation of that system for the stage weights, giving an infinite-horizon terminal cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

AUG_STATES = 4
"""z = [position, velocity, achieved acceleration, previous command]."""


@dataclass(frozen=True)
class AxisModel:
    """Discrete augmented model of one axis: ``z⁺ = a z + b Δu + e d``."""

    dt_s: float
    a: np.ndarray  # (4, 4)
    b: np.ndarray  # (4,)
    e: np.ndarray  # (4,)

    @classmethod
    def build(cls, tau_s: float, drag_per_s: float, dt_s: float) -> AxisModel:
        """Exact ZOH discretisation: lag ``tau_s`` (s), linear drag ``drag_per_s`` (1/s), step ``dt_s``."""
        ac = np.zeros((5, 5))  # continuous [p, v, a | u, d]
        ac[0, 1] = 1.0
        ac[1, 1] = -drag_per_s
        ac[1, 2] = 1.0
        ac[1, 4] = 1.0
        ac[2, 2] = -1.0 / tau_s
        ac[2, 3] = 1.0 / tau_s
        phi = scipy.linalg.expm(ac * dt_s)
        ad, bd, ed = phi[:3, :3], phi[:3, 3], phi[:3, 4]
        a = np.zeros((AUG_STATES, AUG_STATES))
        a[:3, :3] = ad
        a[:3, 3] = bd
        a[3, 3] = 1.0
        b = np.append(bd, 1.0)
        e = np.append(ed, 0.0)
        return cls(dt_s=dt_s, a=a, b=b, e=e)

    def terminal_weight(self, stage_weight: np.ndarray, r_du: float) -> np.ndarray:
        """Riccati cost-to-go matrix (4×4) for diagonal stage weights on z and weight ``r_du`` on Δu."""
        p = scipy.linalg.solve_discrete_are(
            self.a, self.b[:, None], np.diag(stage_weight), np.array([[r_du]])
        )
        return 0.5 * (p + p.T)


class DisturbanceObserver:
    """Per-axis constant-acceleration disturbance from the velocity residual, and the modelled lag state.

    Runs at the controller's call rate (50 Hz), not at the prediction step: each call the axis model,
    discretised for the time since the last call, predicts the velocity from the last estimate, modelled
    achieved acceleration and applied command; the residual against the new velocity estimate, divided
    by the disturbance's effect on velocity, moves ``d`` with time constant ``tau_s``. The achieved
    acceleration is not measured: it is propagated through the lag from the applied commands.
    """

    def __init__(
        self,
        taus_s: tuple[float, float, float],
        drags_per_s: tuple[float, float, float],
        tau_s: float,
        limit_mps2: float,
    ) -> None:
        self._taus = taus_s
        self._drags = drags_per_s
        self._tau_s = tau_s
        self._limit = limit_mps2
        self._coeffs: dict[int, tuple[np.ndarray, ...]] = {}
        self.dist_mps2 = np.zeros(3)
        self.acc_mps2 = np.zeros(3)

    def reset(self, acc_mps2: np.ndarray, dist_mps2: np.ndarray) -> None:
        """Restart from a modelled achieved acceleration and a disturbance guess (NED m/s²)."""
        self.acc_mps2 = np.asarray(acc_mps2, dtype=float).copy()
        self.dist_mps2 = np.clip(dist_mps2, -self._limit, self._limit)

    def step(
        self, dt_us: int, pos_prev: np.ndarray, vel_prev: np.ndarray, u_prev: np.ndarray, vel_now: np.ndarray
    ) -> None:
        """Advance by ``dt_us``: ``u_prev`` was applied from the previous estimate (pos/vel_prev) to now."""
        vp, vv, va, vu, vd, aa, au, gain = self._coefficients(dt_us)
        vel_pred = vp * pos_prev + vv * vel_prev + va * self.acc_mps2 + vu * u_prev + vd * self.dist_mps2
        self.dist_mps2 = np.clip(self.dist_mps2 + gain * (vel_now - vel_pred) / vd, -self._limit, self._limit)
        self.acc_mps2 = aa * self.acc_mps2 + au * u_prev

    def _coefficients(self, dt_us: int) -> tuple[np.ndarray, ...]:
        """Velocity and lag rows of the models discretised for ``dt_us`` (cached; the rate is fixed)."""
        if dt_us not in self._coeffs:
            dt_s = dt_us * 1e-6
            ms = [AxisModel.build(self._taus[j], self._drags[j], dt_s) for j in range(3)]
            rows = [np.array([m.a[i, k] for m in ms]) for i, k in ((1, 0), (1, 1), (1, 2), (1, 3))]
            vd = np.array([m.e[1] for m in ms])
            aa = np.array([m.a[2, 2] for m in ms])
            au = np.array([m.a[2, 3] for m in ms])
            gain = np.full(3, dt_s / (self._tau_s + dt_s))
            if len(self._coeffs) > 8:
                self._coeffs.clear()
            self._coeffs[dt_us] = (*rows, vd, aa, au, gain)
        return self._coeffs[dt_us]
