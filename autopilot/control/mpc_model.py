"""The MPC's prediction model: one translational axis, linearised about hover, with the inner loop in it.

Per axis (NED, m, m/s, m/s²)::

    ṗ = v (+ c)
    v̇ = a − k v + d          k = drag / mass (nominal airframe), d = constant disturbance (estimated)
    ȧ = (u − a) / τ          a = acceleration the inner loop achieves, u = commanded acceleration

discretised exactly (zero-order hold on u and d) at the MPC step. ``c``, the estimate's drift (its
position moving faster than its velocity explains, see :class:`DisturbanceObserver`), adds ``c · dt``
to the position each step; the controller adds that term. The model is in Δu form: the previous input
is in the state, ``z = [p, v, a, u_prev]``, and the increment ``Δu`` is the decision variable,
``z⁺ = A z + B Δu + E d``. It is not the paper's augmented model of eq (14–15): offset-free tracking
comes from the disturbance estimate ``d`` (:class:`DisturbanceObserver`), not from the augmentation,
which only lets the cost and the body-rate bound act on Δu. ``terminal_weight`` solves the discrete Riccati
equation of that system for the stage weights, giving an infinite-horizon terminal cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flightkit.frames import GRAVITY_MPS2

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
    """Per-axis constant disturbances of the estimate's motion, and the modelled lag state.

    Two constants per axis, both what makes the model explain the estimate it is fed:

    - ``dist_mps2`` (d): an acceleration (wind, mass and drag error), from the velocity residual;
    - ``drift_mps`` (c): the rate at which the estimated position moves beyond its estimated velocity,
      ``ṗ̂ = v̂ + c``, from the position residual. A navigation filter whose velocity is off by a slowly
      varying bias keeps pulling its position towards the fixes (each GPS update moves p̂ more than v̂
      explains); without c a controller holding p̂ on the reference is left with an offset of c over its
      position gain. ``c`` is that velocity bias (true velocity ≈ v̂ + c).

    Runs at the controller's call rate (50 Hz), not at the prediction step. Each call the axis model,
    discretised for the time since the last call, predicts the velocity from the last estimate, modelled
    achieved acceleration, applied command and ``d``; the residual against the new velocity estimate,
    divided by the disturbance's effect on velocity, moves ``d`` with time constant ``tau_s``. The
    drift needs no model: the position step minus what the two velocity estimates explain
    (trapezoidal), per second, moves ``c`` with time constant ``drift_tau_s`` (0 keeps c at zero), so
    model errors during manoeuvres do not leak into it. The achieved acceleration is not measured: it
    is propagated through the lag from the applied commands.
    """

    def __init__(
        self,
        taus_s: tuple[float, float, float],
        drags_per_s: tuple[float, float, float],
        tau_s: float,
        limit_mps2: float,
        drift_tau_s: float = 0.0,
        drift_limit_mps: float = 0.0,
    ) -> None:
        self._taus = taus_s
        self._drags = drags_per_s
        self._tau_s = tau_s
        self._limit = limit_mps2
        self._drift_tau_s = drift_tau_s
        self._drift_limit = drift_limit_mps if drift_tau_s > 0.0 else 0.0
        self._coeffs: dict[int, tuple[np.ndarray, ...]] = {}
        self.dist_mps2 = np.zeros(3)
        self.drift_mps = np.zeros(3)
        self.acc_mps2 = np.zeros(3)

    def reset(self, acc_mps2: np.ndarray, dist_mps2: np.ndarray) -> None:
        """Restart from a modelled achieved acceleration and a disturbance guess (NED m/s²); no drift."""
        self.acc_mps2 = np.asarray(acc_mps2, dtype=float).copy()
        self.dist_mps2 = np.clip(dist_mps2, -self._limit, self._limit)
        self.drift_mps = np.zeros(3)

    def step(
        self,
        dt_us: int,
        pos_prev: np.ndarray,
        vel_prev: np.ndarray,
        u_prev: np.ndarray,
        pos_now: np.ndarray,
        vel_now: np.ndarray,
    ) -> None:
        """Advance by ``dt_us``: ``u_prev`` was applied from the previous estimate (pos/vel_prev) to now."""
        vv, va, vu, vd, aa, au, gain, drift_gain = self._coefficients(dt_us)
        acc, dist = self.acc_mps2, self.dist_mps2
        vel_pred = vv * vel_prev + va * acc + vu * u_prev + vd * dist
        self.dist_mps2 = _clamp(dist + gain * (vel_now - vel_pred) / vd, self._limit)
        self.acc_mps2 = aa * acc + au * u_prev
        if self._drift_limit > 0.0:
            unexplained_mps = (pos_now - pos_prev) / (dt_us * 1e-6) - 0.5 * (vel_prev + vel_now)
            self.drift_mps = _clamp(
                self.drift_mps + drift_gain * (unexplained_mps - self.drift_mps), self._drift_limit
            )

    def _coefficients(self, dt_us: int) -> tuple[np.ndarray | float, ...]:
        """Velocity and lag rows of the models discretised for ``dt_us``, and the two observer gains
        (cached; the rate is fixed)."""
        if dt_us not in self._coeffs:
            dt_s = dt_us * 1e-6
            ms = [AxisModel.build(self._taus[j], self._drags[j], dt_s) for j in range(3)]

            def row(i: int, k: int) -> np.ndarray:
                return np.array([m.a[i, k] for m in ms])

            vd = np.array([m.e[1] for m in ms])
            gain = np.full(3, dt_s / (self._tau_s + dt_s))
            drift_gain = dt_s / (self._drift_tau_s + dt_s) if self._drift_tau_s > 0.0 else 0.0
            if len(self._coeffs) > 8:
                self._coeffs.clear()
            velocity_rows = (row(1, 1), row(1, 2), row(1, 3), vd)
            self._coeffs[dt_us] = (*velocity_rows, row(2, 2), row(2, 3), gain, drift_gain)
        return self._coeffs[dt_us]


def _clamp(values: np.ndarray, limit: float) -> np.ndarray:
    """``values`` clipped to [−limit, limit] (``np.clip``'s result, at a third of its cost on 3 elements)."""
    return np.minimum(np.maximum(values, -limit), limit)


class MassEstimator:
    """The true mass relative to the nominal one (``ratio`` = m̂ / m_nominal), from the vertical disturbance.

    The shared thrust vector turns an acceleration into a force with the nominal mass, so a vehicle of
    another mass realises ``g e_z + (m_nominal / m) (u − g e_z)``: a gain error on every axis, which an
    additive disturbance only hides in steady state (horizontally the loop gain changes with the mass).
    In steady flight the vertical disturbance estimate ``d_z`` is ``(1 − r)(g − u_z)`` with ``r`` the
    ratio of realised to commanded specific force; each call moves the share ``dt / (τ + dt)`` of it (in
    the logarithm of r) from ``d_z`` into ``ratio``, so ``d`` keeps the fast, additive part and
    ``ratio`` the slow, multiplicative one (PX4 estimates the hover thrust for the same reason). The
    controller hands the thrust vector :meth:`to_nominal` of its command.
    """

    RATIO_RANGE = (0.5, 2.0)

    def __init__(self, tau_s: float) -> None:
        self._tau_s = tau_s
        self.ratio = 1.0

    def reset(self) -> None:
        """Back to the nominal mass."""
        self.ratio = 1.0

    def step(self, dt_s: float, observer: DisturbanceObserver, u_z_mps2: float) -> None:
        """Take a share of the vertical disturbance into the mass (``u_z_mps2``: the applied command)."""
        lift_mps2 = GRAVITY_MPS2 - u_z_mps2  # commanded upward specific force
        if self._tau_s <= 0.0 or dt_s <= 0.0 or lift_mps2 < 0.5 * GRAVITY_MPS2:
            return
        realised = 1.0 - float(observer.dist_mps2[2]) / lift_mps2
        if realised <= 0.0:
            return
        lo, hi = self.RATIO_RANGE
        share = dt_s / (self._tau_s + dt_s)
        new_ratio = min(max(self.ratio * realised ** (-share), lo), hi)
        left = realised * new_ratio / self.ratio  # what the disturbance still has to explain
        self.ratio = new_ratio
        observer.dist_mps2[2] = (1.0 - left) * lift_mps2

    def to_nominal(self, u_mps2: np.ndarray) -> np.ndarray:
        """The acceleration to ask the nominal-mass thrust vector for, so that ``u_mps2`` is realised."""
        return _scale_specific_force(u_mps2, self.ratio, 1.0)

    def from_nominal(self, a_mps2: np.ndarray) -> np.ndarray:
        """The acceleration realised by a nominal-mass command ``a_mps2`` (the inverse of ``to_nominal``)."""
        return _scale_specific_force(a_mps2, 1.0, self.ratio)


def _scale_specific_force(acc_ned_mps2: np.ndarray, times: float, over: float) -> np.ndarray:
    """``g e_z + (acc − g e_z) · times / over`` (m/s², NED; new array): the specific force scaled."""
    out = np.array(acc_ned_mps2, dtype=float)
    out[2] -= GRAVITY_MPS2
    out *= times
    out /= over
    out[2] += GRAVITY_MPS2
    return out
