"""The position MPC's problem (the paper's eq 14–15), and what the controllers that solve it share.

For the three NED axes at once (decoupled models, one sparse problem in the variables
``x = [z_0 … z_N, Δu_0 … Δu_{N−1}]`` per axis)::

    min  Σ_{k=1}^{N−1} (z_k − z_k^ref)ᵀ Q (z_k − z_k^ref) + (z_N − z_N^ref)ᵀ P_N (z_N − z_N^ref)
         + Σ_{k=0}^{N−1} r_Δu Δu_k²
    s.t. z_0 = [0, v̂, â, u_prev],  z_{k+1} = A z_k + B Δu_k + E d̂ + F ĉ     (dynamics, equalities)
         u_min ≤ u_k ≤ u_max                      (thrust vertically, tilt horizontally: u_k = z_{k+1}[3])
         |Δu_k| ≤ g · ω_max · dt                  (horizontal: the paper's body-rate constraint; Δu_0
                                                   spans one 50 Hz call, so its bound is g · ω_max / 50 Hz)

with ``z = [p, v, a, u_prev]`` per axis (see :mod:`autopilot.control.mpc_model`), Q = diag(q_pos, q_vel,
0, r_u) and P_N the Riccati terminal weight. Positions are relative to the current estimate (the model
is translation invariant). The reference z^ref comes from the whole horizon (positions, velocities,
and the acceleration the model must achieve: the reference acceleration plus drag compensation minus
the estimated disturbance d̂), which is what gives preview and offset-free tracking. ĉ
(F = [dt, 0, 0, 0]) is the estimate's drift: the rate at which the estimated position moves beyond
what the estimated velocity explains (a biased velocity estimate that the GPS keeps correcting); the
velocity reference is shifted by −ĉ so that the estimated position, not the estimated velocity,
follows the reference.

:class:`TrackingProblem` holds it as QP data, ``½ xᵀ P x + qᵀ x`` subject to ``A_eq x = b`` and the
inequality rows; the matrices are built once and each step writes only q and b. Two controllers solve
it: the MPC (:mod:`autopilot.control.mpc_position`, OSQP with the inequality rows) and the LQR
(:mod:`autopilot.control.lqr_position`, closed form without them, its u_0 then clipped at the bounds).
:class:`PreviewController` is what both do around the solve: the disturbance, drift and mass
observers, the reference at the prediction times, and the first command u_0 through the shared thrust
vector (eq 17–18), scaled by the estimated mass (:class:`MassEstimator`: the thrust vector assumes the
nominal one).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from autopilot.control.interface import ReferenceShape, SolverStats
from autopilot.control.mpc_model import AUG_STATES, AxisModel, DisturbanceObserver, MassEstimator
from autopilot.control.pid_position import POSITION_RATE_HZ, heading_of
from autopilot.control.thrust_vector import AccelerationLimits, ThrustVector, ThrustVectorConfig
from autopilot.paramspec import param
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from flightkit.airframe import Airframe, load_airframe
from flightkit.frames import GRAVITY_MPS2

_OBSERVER_GAP_MAX_US = 100_000  # a longer gap between calls restarts the observer's prediction


@dataclass
class MpcConfig:
    """Weights, model and solver settings of the linear MPC (prefix LMPC_); the LQR flies the same
    model and weights."""

    horizon: int = param("LMPC_HORIZON", 20, 5, 80, "", "Prediction horizon (steps)", is_int=True)
    dt_s: float = param("LMPC_DT_S", 0.05, 0.02, 0.2, "s", "Prediction step (the reference horizon spacing)")
    q_pos_xy: float = param(
        "LMPC_Q_POS_XY", 200.0, 0.0, 5000.0, "1/m^2", "Weight on horizontal position error"
    )
    q_pos_z: float = param("LMPC_Q_POS_Z", 40.0, 0.0, 1000.0, "1/m^2", "Weight on vertical position error")
    q_vel_xy: float = param(
        "LMPC_Q_VEL_XY", 20.0, 0.0, 1000.0, "s^2/m^2", "Weight on horizontal velocity error"
    )
    q_vel_z: float = param("LMPC_Q_VEL_Z", 4.0, 0.0, 1000.0, "s^2/m^2", "Weight on vertical velocity error")
    r_du_xy: float = param(
        "LMPC_R_DU_XY", 1.0, 0.001, 1000.0, "s^4/m^2", "Weight on horizontal command change"
    )
    r_du_z: float = param("LMPC_R_DU_Z", 0.5, 0.001, 1000.0, "s^4/m^2", "Weight on vertical command change")
    r_u: float = param("LMPC_R_U", 0.05, 0.0, 100.0, "s^4/m^2", "Weight on command minus its reference")
    tau_xy_s: float = param("LMPC_TAU_XY", 0.16, 0.01, 1.0, "s", "Horizontal accel lag (attitude loop)")
    tau_z_s: float = param("LMPC_TAU_Z", 0.04, 0.01, 1.0, "s", "Vertical accel lag (motors)")
    tau_dist_s: float = param("LMPC_TAU_DIST", 0.5, 0.05, 10.0, "s", "Disturbance observer time constant")
    dist_max_mps2: float = param(
        "LMPC_DIST_MAX", 5.0, 0.0, 9.0, "m/s^2", "Bound on the estimated disturbance"
    )
    tau_drift_s: float = param(
        "LMPC_TAU_DRIFT", 0.5, 0.0, 20.0, "s", "Estimate drift observer time constant (0 = off)"
    )
    drift_max_mps: float = param(
        "LMPC_DRIFT_MAX", 0.2, 0.0, 2.0, "m/s", "Bound on the estimate's position drift beyond its velocity"
    )
    tau_mass_s: float = param(
        "LMPC_TAU_MASS", 3.0, 0.0, 60.0, "s", "Mass estimate time constant (0 = nominal mass)"
    )
    rate_max_dps: float = param(
        "LMPC_RATE_MAX", 220.0, 10.0, 1000.0, "deg/s", "Body rate bounding the horizontal command change"
    )
    budget_ms: float = param(
        "LMPC_BUDGET_MS", 0.0, 0.0, 40.0, "ms",
        "Solver wall-time budget per step (0 = none: lockstep flights then repeat exactly)",
    )
    max_iter: int = param("LMPC_MAX_ITER", 400, 10, 4000, "", "OSQP iteration limit", is_int=True)
    eps: float = param("LMPC_EPS", 1e-3, 1e-6, 1e-1, "", "OSQP absolute and relative tolerance")


class TrackingProblem:
    """The problem above as QP data: matrices built once, the vectors q and b written each step."""

    def __init__(self, config: MpcConfig, limits: AccelerationLimits, drag_per_s: np.ndarray) -> None:
        """``limits``: the thrust vector's acceleration bounds; ``drag_per_s``: drag / mass per NED axis."""
        cfg = config
        self.n = int(cfg.horizon)
        self.dt_s = cfg.dt_s
        self.drag_per_s = drag_per_s
        self.taus_s = (cfg.tau_xy_s, cfg.tau_xy_s, cfg.tau_z_s)
        self.models = [AxisModel.build(self.taus_s[j], float(drag_per_s[j]), cfg.dt_s) for j in range(3)]
        self.stage = np.array(
            [
                [cfg.q_pos_xy, cfg.q_vel_xy, 0.0, cfg.r_u],
                [cfg.q_pos_xy, cfg.q_vel_xy, 0.0, cfg.r_u],
                [cfg.q_pos_z, cfg.q_vel_z, 0.0, cfg.r_u],
            ]
        )
        self.r_du = (cfg.r_du_xy, cfg.r_du_xy, cfg.r_du_z)
        self.terminal = np.stack(
            [self.models[j].terminal_weight(self.stage[j], self.r_du[j]) for j in range(3)]
        )
        self.u_min = np.array([-limits.horizontal_mps2, -limits.horizontal_mps2, -limits.up_max_mps2])
        self.u_max = np.array([limits.horizontal_mps2, limits.horizontal_mps2, limits.down_max_mps2])
        self.du_max_mps2 = GRAVITY_MPS2 * math.radians(cfg.rate_max_dps) * cfg.dt_s
        self.du_first_max_mps2 = GRAVITY_MPS2 * math.radians(cfg.rate_max_dps) / POSITION_RATE_HZ
        self._build_matrices()
        self._build_vectors()

    def _build_matrices(self) -> None:
        n, nz = self.n, AUG_STATES
        self.n_states = nz * (n + 1)  # state variables per axis
        self.n_axis_vars = self.n_states + n  # variables per axis
        p_blocks, a_eq, a_u, a_du = [], [], [], []
        for j, m in enumerate(self.models):
            p_blocks.append(
                sp.block_diag(
                    [
                        sp.csc_matrix((nz, nz)),
                        sp.kron(sp.eye(n - 1), sp.diags(self.stage[j])),
                        sp.csc_matrix(self.terminal[j]),
                        self.r_du[j] * sp.eye(n),
                    ]
                )
            )
            ax = sp.eye(self.n_states) - sp.kron(sp.eye(n + 1, k=-1), sp.csc_matrix(m.a))
            bu = -sp.kron(sp.vstack([sp.csc_matrix((1, n)), sp.eye(n)]), sp.csc_matrix(m.b[:, None]))
            a_eq.append(sp.hstack([ax, bu]))
            # u_k = z_{k+1}[3], k = 0..N-1
            sel_u = sp.csc_matrix(
                (np.ones(n), (np.arange(n), nz * np.arange(1, n + 1) + 3)), shape=(n, self.n_axis_vars)
            )
            a_u.append(sel_u)
            if j < 2:
                a_du.append(sp.hstack([sp.csc_matrix((n, self.n_states)), sp.eye(n)]))
            else:
                a_du.append(sp.csc_matrix((0, self.n_axis_vars)))
        self.cost = sp.block_diag(p_blocks, format="csc")
        """P of ``½ xᵀ P x`` (symmetric; OSQP takes its upper triangle)."""
        self.dynamics = sp.block_diag(a_eq, format="csc")
        """A_eq: the initial state and the dynamics, ``A_eq x = b``."""
        self.n_eq = 3 * self.n_states
        self.bound_rows = sp.vstack([sp.block_diag(a_u), sp.block_diag(a_du)], format="csc")
        """The inequality rows: u_k of every axis, then Δu_k of the horizontal axes."""
        self.bound_kinds: tuple[tuple[slice, str], ...] = (
            (slice(0, 2 * n), "tilt"),
            (slice(2 * n, 3 * n), "thrust"),
            (slice(3 * n, 5 * n), "du"),
        )
        """The kind of constraint (:data:`flightkit.solves.CONSTRAINT_KINDS`) of each range of
        :attr:`bound_rows`: the horizontal u box (the tilt limit), the vertical one (thrust), Δu."""
        # Δu_0 is the change from the command applied one call (1/50 s) ago; later ones span dt each.
        du_axis = np.full(n, self.du_max_mps2)
        du_axis[0] = self.du_first_max_mps2
        du_rows = np.tile(du_axis, 2)
        self.bound_lo = np.concatenate([np.repeat(self.u_min, n), -du_rows])
        self.bound_hi = np.concatenate([np.repeat(self.u_max, n), du_rows])
        self.u0_index = np.arange(3) * self.n_axis_vars + AUG_STATES + 3
        """Where u_0 = z_1[3] of each axis is in x."""

    def _build_vectors(self) -> None:
        n, nz = self.n, AUG_STATES
        self.origin_ned_m = np.zeros(3)
        """The estimate's position the step's positions are relative to (NED m)."""
        self.q = np.zeros(3 * self.n_axis_vars)
        """q of ``qᵀ x``, written by :meth:`write_step` (zero on the Δu variables)."""
        self._eq_rhs = np.zeros((3, n + 1, nz))
        self.b = self._eq_rhs.reshape(-1)
        """b of ``A_eq x = b`` (a view), written by :meth:`write_step`."""
        self._e = np.stack([m.e for m in self.models])  # (3, 4)
        self._f = np.zeros((3, nz))  # effect of the estimate's drift c per step: p += c · dt
        self._f[:, 0] = self.dt_s
        # Per-step work arrays: the reference z^ref per axis and step, and views of q by axis and step.
        self._zref = np.zeros((3, n + 1, nz))
        self._zref_by_step = self._zref.transpose(1, 0, 2)  # (N+1, 3, 4) view
        self._qz = self.q.reshape(3, self.n_axis_vars)[:, : self.n_states].reshape(3, n + 1, nz)  # view of q
        self._neg_stage = -self.stage[:, None, :]
        self._neg_terminal = -self.terminal

    def write_step(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        acc_model: np.ndarray,
        u_prev: np.ndarray,
        rows: tuple[np.ndarray, np.ndarray, np.ndarray],
        dist: np.ndarray,
        drift: np.ndarray,
    ) -> None:
        """Write q and b for this step.

        ``pos``/``vel``: the estimate (NED m, m/s); ``acc_model``: the modelled achieved acceleration;
        ``u_prev``: the command applied, within the bounds; ``rows``: reference position, velocity and
        acceleration at the N+1 prediction times; ``dist``/``drift``: the observers' d̂ (m/s²) and ĉ (m/s).
        """
        n = self.n
        ref_pos, ref_vel, ref_acc = rows
        self.origin_ned_m[:] = pos
        # z^ref written in place, step-major view (N+1, 3, 4) of the per-axis array.
        zr = self._zref_by_step
        # Positions relative to the current estimate: the model is translation invariant, and small
        # numbers keep OSQP's relative tolerances meaningful (absolute positions would bias the optimum).
        np.subtract(ref_pos, pos, out=zr[:, :, 0])
        # The estimated velocity that moves the estimated position along the reference: ṗ̂ = v̂ + c.
        np.subtract(ref_vel, drift, out=zr[:, :, 1])
        # Acceleration the model's lag state must reach to follow the reference: a + k·v_ref − d̂.
        a_need = zr[:, :, 2]
        np.multiply(self.drag_per_s, zr[:, :, 1], out=a_need)
        a_need += ref_acc
        a_need -= dist
        zr[1:, :, 3] = a_need[:-1]
        zr[0, :, 3] = 0.0
        zref, qz = self._zref, self._qz
        np.multiply(self._neg_stage, zref, out=qz)
        qz[:, 0, :] = 0.0
        np.einsum("jab,jb->ja", self._neg_terminal, zref[:, n, :], out=qz[:, n, :])

        eq_rhs = self._eq_rhs
        eq_rhs[:, 0, 0] = 0.0
        eq_rhs[:, 0, 1] = vel
        eq_rhs[:, 0, 2] = acc_model
        eq_rhs[:, 0, 3] = u_prev
        eq_rhs[:, 1:, :] = (self._e * dist[:, None] + self._f * drift[:, None])[:, None, :]


class PreviewController(ABC):
    """What the MPC and the LQR do around solving :class:`TrackingProblem` (a :class:`Solver` at the
    position level: None when a step has no answer).

    Each 50 Hz step: the observers take in the estimate, the reference is read at the prediction times,
    the problem's vectors are written, :meth:`_solve` gives u_0, and u_0 (scaled by the estimated mass)
    goes through the thrust vector. A step has no answer when the estimate or the reference is not
    finite, or when :meth:`_solve` has none.
    """

    def __init__(
        self,
        config: MpcConfig | None = None,
        thrust_config: ThrustVectorConfig | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        self.config = cfg = config or MpcConfig()
        af = airframe or load_airframe()
        self.thrust_vector = ThrustVector(thrust_config or ThrustVectorConfig(), af)
        drag_per_s = (
            np.array([af.drag_coeff_xy_n_s_per_m, af.drag_coeff_xy_n_s_per_m, af.drag_coeff_z_n_s_per_m])
            / af.mass_kg
        )
        self.problem = problem = TrackingProblem(cfg, self.thrust_vector.limits(), drag_per_s)
        self.observer = DisturbanceObserver(
            problem.taus_s, tuple(float(k) for k in drag_per_s), cfg.tau_dist_s, cfg.dist_max_mps2,
            cfg.tau_drift_s, cfg.drift_max_mps,
        )
        self.mass = MassEstimator(cfg.tau_mass_s)
        self._u_applied: np.ndarray  # the command applied last (NED m/s²), set by reset and applied
        self._prev: tuple[int, np.ndarray, np.ndarray] | None  # the last estimate observed (t µs, p, v)
        self.reset(EstimatedState(time_us=0), None)

    @abstractmethod
    def _solve(self, u_prev: np.ndarray) -> np.ndarray | None:
        """u_0 per NED axis (m/s²) from the problem's vectors as written this step, or None if no answer;
        ``u_prev``: the applied command within the bounds (z_0's last entry)."""

    @abstractmethod
    def solver_stats(self) -> SolverStats:
        """Counts and the last solve."""

    def reset(self, state: EstimatedState, last: AttitudeThrustSetpoint | None) -> None:
        """Continue from ``last`` (u_prev = its acceleration); the disturbance starts as what explains it."""
        acc_last = np.zeros(3)
        if last is not None and np.isfinite(last.acc_cmd_ned_mps2).all():
            acc_last = np.asarray(last.acc_cmd_ned_mps2, dtype=float).copy()
        dist = np.zeros(3)
        accel, vel = state.accel_ned_mps2, state.vel_ned_mps
        if last is not None and np.isfinite(accel).all() and np.isfinite(vel).all():
            dist = accel - acc_last + self.problem.drag_per_s * vel
        self.observer.reset(acc_last, dist)
        self.mass.reset()
        self._u_applied = acc_last
        self._prev = None

    def update(self, state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint | None:
        """One 50 Hz step; None if the estimate or reference is not finite or the solve has no answer."""
        pos, vel = state.pos_ned_m, state.vel_ned_mps
        if not (np.isfinite(pos).all() and np.isfinite(vel).all()):
            self._prev = None
            return None
        self._observe(state)
        rows = self._reference_rows(ref)
        if rows is None:
            return None
        problem, observer = self.problem, self.observer
        u_prev = np.minimum(np.maximum(self._u_applied, problem.u_min), problem.u_max)
        problem.write_step(pos, vel, observer.acc_mps2, u_prev, rows, observer.dist_mps2, observer.drift_mps)
        u0 = self._solve(u_prev)
        if u0 is None:
            return None
        yaw = float(ref.yaw_rad[0]) if len(ref.yaw_rad) else math.nan
        if not math.isfinite(yaw):
            yaw = heading_of(state)
        a = self.mass.to_nominal(u0)
        return self.thrust_vector.setpoint(state.time_us, a[0], a[1], a[2], yaw)

    def applied(self, command: AttitudeThrustSetpoint) -> None:
        """Keep what the setpoint flown realises (with the estimated mass) as the applied command."""
        self._u_applied = self.mass.from_nominal(command.acc_cmd_ned_mps2)

    @property
    def reference_shape(self) -> ReferenceShape:
        """The horizon it reads: N + 1 rows at its prediction step."""
        return ReferenceShape(self.problem.dt_s, self.problem.n)

    def _observe(self, state: EstimatedState) -> None:
        """Update the disturbance estimate over the time since the previous call (if plausible)."""
        pos, vel = np.asarray(state.pos_ned_m, dtype=float), np.asarray(state.vel_ned_mps, dtype=float)
        prev, self._prev = self._prev, (state.time_us, pos.copy(), vel.copy())
        if prev is None:
            return
        dt_us = state.time_us - prev[0]
        if 0 < dt_us <= _OBSERVER_GAP_MAX_US:
            self.observer.step(dt_us, prev[1], prev[2], self._u_applied, pos, vel)
            self.mass.step(dt_us * 1e-6, self.observer, float(self._u_applied[2]))

    def _reference_rows(self, ref: ReferenceHorizon) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Reference pos/vel/acc at the N+1 prediction times, or None if unusable."""
        n, dt_s = self.problem.n, self.problem.dt_s
        pos, vel, acc = (
            np.asarray(a, dtype=float) for a in (ref.pos_ned_m, ref.vel_ned_mps, ref.acc_ned_mps2)
        )
        rows = min(len(pos), len(vel), len(acc))
        if rows == 0 or not (ref.dt_s > 0.0):
            return None
        if abs(ref.dt_s - dt_s) < 1e-9 and rows >= n + 1:
            pos, vel, acc = pos[: n + 1], vel[: n + 1], acc[: n + 1]
        else:
            pos, vel, acc = _resample(pos[:rows], vel[:rows], acc[:rows], ref.dt_s, dt_s, n + 1)
        if not (np.isfinite(pos).all() and np.isfinite(vel).all() and np.isfinite(acc).all()):
            return None
        return pos, vel, acc


def _resample(
    pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, dt_in_s: float, dt_out_s: float, rows_out: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows at ``k · dt_out_s``: interpolated inside, extrapolated at constant velocity past the end."""
    t_in = np.arange(len(pos)) * dt_in_s
    t_out = np.arange(rows_out) * dt_out_s
    out_p, out_v, out_a = np.empty((rows_out, 3)), np.empty((rows_out, 3)), np.empty((rows_out, 3))
    beyond = np.maximum(t_out - t_in[-1], 0.0)
    for j in range(3):
        out_p[:, j] = np.interp(t_out, t_in, pos[:, j]) + beyond * vel[-1, j]
        out_v[:, j] = np.interp(t_out, t_in, vel[:, j])
        out_a[:, j] = np.where(beyond > 0.0, 0.0, np.interp(t_out, t_in, acc[:, j]))
    return out_p, out_v, out_a
