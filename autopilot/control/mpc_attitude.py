"""Attitude + vertical MPC on OSQP (the paper's eq 13 / Fig 1): attitude/thrust setpoint → u1..u4.

Replaces the attitude P + rate PID: each call (250 Hz, the IMU frame) solves one sparse QP over the
horizon of :mod:`autopilot.control.mpc_attitude_model` (12 states: z, w, φ, θ, ψ, p, q, r and the four
lagged wrench components; inputs u1..u4 of eq 10) and returns the first input as a
:class:`TorqueThrustSetpoint`, for the allocator (the inverse of eq 10) to turn into motor commands::

    min  Σ_{k=1}^{N−1} x_kᵀ Q x_k + x_Nᵀ P_N x_N + Σ_{k=0}^{N−1} u_kᵀ R u_k + w_soft ‖s‖²
    s.t. x_0 = x̂,  x_{k+1} = A x_k + B u_k                        (deviations from the trim)
         |p_k|, |q_k|, |r_k| ≤ MC_*RATE_MAX + s_rate                k = 2..N    "rate"
         |φ_k|, |θ_k| ≤ MPC_TILTMAX_AIR + 1° + s_tilt               k = 2..N    "tilt"
         MOT_CMD_MIN² ≤ ω_i²/ω_max² ≤ MOT_CMD_MAX², motors 1..4     k = 0..N−1  "motor"
         MPC_THR_MIN ≤ T / T_max ≤ MPC_THR_MAX                      k = 0..N−1  "thrust"
                                      (a side the motor rows imply is left out)

Q and R are diagonal weights per second (times the prediction step); P_N is the discrete Riccati
solution, the infinite-horizon terminal cost. The QP's inputs are the four motor shares ω_i²/ω_max²
(eq 10 maps them linearly to u1..u4), so the motor limits are plain bounds on the variables; every
variable is scaled to O(1). Rate and tilt bounds are soft: one slack per axis, shared by the
horizon, with a quadratic penalty 1000 times the largest stage weight, so the QP stays feasible when
the vehicle is already beyond a bound (a disturbance, a take-over) and a bound gives way by about
2.5 % of itself in the steepest steps (tests: a ±35° roll step). Motors and thrust are hard.

**Trim and references.** The model runs in deviation from the trim: the setpoint's collective thrust,
and the torque ``ω × Jω`` at the measured rates (the gyroscopic term, as the rate PID adds it). The
attitude reference is the rotation from the estimate to the setpoint, ``q̂⁻¹ ⊗ q_sp`` as a rotation
vector in body FRD (the short way round, so yaw wraps by itself), held over the horizon. The tilt
rows bound roll and pitch linearised about the setpoint's (ZYX Euler) roll and pitch: a box, with a
1° margin beyond ``MPC_TILTMAX_AIR`` so that a setpoint at the limit (the position loop saturates
there) is not itself on the bound, which would leave the QP degenerate and ADMM slow. The position
loop already keeps the setpoint within the limit; the rows keep the plan from overshooting it.

The vertical channel has two modes. Without a reference horizon in the setpoint it follows the
commanded collective thrust's implied vertical acceleration: z, w are weighted as deviations from the
path ``z + w t + a_sp t²/2`` that the setpoint's thrust flies without motor lag
(``a_sp = g − T_sp (R(q_sp) e_z)_z / m``), so the MPC leads the motor lag, and when the motor bounds
make it cut thrust for the torques it plans to win the lost height back. With the setpoint's
``reference`` (the :class:`ReferenceHorizon` the position loop tracked; the flight core passes it on)
z and w are weighted against its vertical position and velocity at the prediction times: the MPC then
also closes the altitude loop itself (the paper's altitude MPC), on top of what the thrust setpoint
does.

**Rate bounds.** ``MC_*RATE_MAX``, or the setpoint's ``rate_max_frd_rps`` where tighter (the flight
core's touchdown limit), from the second predicted state on (the first is the measurement's:
:data:`_FIRST_BOUNDED_STEP`); the command's ``rates_frd_rps`` are the planned rates of the next step.
The plan starts from the measured rates, except for a frame in which they jump further from the
model's prediction than :data:`_RATE_JUMP_MAX_RPS` (an impulse from outside: the ground at touchdown).

**Lag state.** The achieved thrust and torques are not measured: they are propagated through the motor
lag from the commands applied between calls; the caller says which command it flew each step
(``applied``: the MPC's own, or its fallback's).

**Warm start and budget.** A solve starts from the optimum of the QP without its inequality rows
(primal and dual: two fixed linear maps of x̂ and the vertical reference's linear cost; without a
reference, the LQR solution of the same weights), which is the QP's optimum whenever no bound is
active, so such a solve ends at the first termination check. After a solve with a bound active it
starts from that solution instead (OSQP's own warm start): bounds that bind tend to bind for a while,
and their multipliers are then already there (in a held full-thrust climb 15 iterations instead of
80-160; in the ±35° roll step 2550 iterations in all instead of 4590, the bound then giving way by
2.3 % instead of 1.3 %, the solver's tolerance). OSQP stops after
``AMPC_MAX_ITER`` iterations, never on wall time, so one seed stays one flight. On the nominal square
the solves end at the first check (5 iterations, p99 too; at most 30, tuning seeds 1000-1005). A solve not
``solved`` within that budget, or non-finite input, is a *failure*: ``update`` returns None and the
caller flies its fallback (attitude P + rate PID) for that step. The controller is a
:class:`autopilot.control.interface.Solver`; ``solver_stats`` names the kinds of bound active in the
last solution (:class:`ConstraintKind`, lower case).
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp
import scipy.sparse.linalg

from autopilot.control.allocation import AllocationConfig
from autopilot.control.attitude import AttitudeConfig
from autopilot.control.interface import ACTIVE_MULTIPLIER, ReferenceShape, SolverStats
from autopilot.control.mpc_attitude_model import INPUTS, STATES, AttitudeModel, state_index, terminal_weight
from autopilot.control.pid_position import POSITION_RATE_HZ
from autopilot.control.thrust_vector import ThrustVectorConfig
from autopilot.paramspec import config_from_values, param
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon, TorqueThrustSetpoint
from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, euler_from_quat, quat_conjugate, quat_multiply

_SOFT_WEIGHT = 1000.0
"""Quadratic penalty on a soft bound's scaled slack, relative to the largest scaled stage weight."""

_TILT_MARGIN_RAD = math.radians(1.0)
"""How far beyond MPC_TILTMAX_AIR the tilt rows sit (see the module text)."""

_EPS_ABS = 1e-6
"""OSQP's absolute tolerance: negligible, AMPC_EPS (relative) decides. The scaled problem's residuals
are O(1), but its yaw gradients are small: an absolute tolerance near AMPC_EPS would leave yaw unsolved."""

_RHO = 1.0
"""OSQP's initial step size; with OSQP's own scaling off (the variables are scaled here), the fewest
iterations in the tail of aggressive steps."""

_HEIGHT_SCALE_M = 0.1
_SPEED_SCALE_MPS = 1.0
"""Scales of the vertical deviations in the QP's variables (their size over a horizon)."""

_LAG_FRESH_US = 20_000
"""A lag estimate older than this (µs) is stale: ``reset`` then takes the given command as achieved."""

_GAP_MAX_US = 100_000
"""A longer gap between calls (µs) restarts the lag estimate from the last command."""

_FIRST_BOUNDED_STEP = 2
"""The first predicted state with rate and tilt rows. x_1 is set by the estimate and the torques already
achieved (the motor lag): the first input moves its rates by at most its angular acceleration times
1.4 ms (8 ms steps, 20 ms lag), about 6 deg/s. A bound on x_1 is a bound on the measurement: after an
impulse the vehicle did not cause its slack is forced (a take-over at 228 deg/s: ADMM needed 220
iterations for what is solved in 20 without it). In undisturbed flight nothing is lost: this solve's x_1
was the previous solve's x_2, which was bounded."""

_RATE_JUMP_MAX_RPS = math.radians(20.0)
"""A measured body rate further than this from the model's prediction of it, one frame on, is an
impulse from outside, not the vehicle's rotation: the plant levels a tilted vehicle at touchdown within
one physics step, and the gyro's frame mean reads 130-320 deg/s for that one frame, the vehicle at rest
at its end. For that frame the plan starts from the prediction (the next frame's measurement is taken
whatever it is); planning from it would brake a rotation that is over with every motor at a bound, on
the ground (80-110 iterations on the tuning seeds 1000-1005, over the budget on seed 1000). In flight
the prediction is off by at most 3.3 deg/s (squares of tuning seeds 1000, 1001), in a ±35° roll step
never by 20 deg/s; the touchdown frames there read 247 and 321 deg/s."""

_RATE_STATES = [state_index(ch, 1) for ch in (1, 2, 3)]
_TILT_STATES = [state_index(ch, 0) for ch in (1, 2)]


class ConstraintKind(enum.Flag):
    """The kinds of constraint the MPC has; a solve reports the set of kinds at a bound."""

    NONE = 0
    RATE = enum.auto()  # 1: a body rate at MC_*RATE_MAX
    MOTOR = enum.auto()  # 2: a motor at MOT_CMD_MIN or MOT_CMD_MAX
    TILT = enum.auto()  # 4: roll or pitch at MPC_TILTMAX_AIR (+1°)
    THRUST = enum.auto()  # 8: collective thrust at MPC_THR_MIN or MPC_THR_MAX


CONSTRAINT_KINDS: tuple[ConstraintKind, ...] = (
    ConstraintKind.RATE,
    ConstraintKind.MOTOR,
    ConstraintKind.TILT,
    ConstraintKind.THRUST,
)
"""Every kind, in bit order."""


def kind_names(kinds: ConstraintKind) -> tuple[str, ...]:
    """The names (lower case, as in :class:`SolverStats`) of the kinds in ``kinds``, in bit order."""
    return tuple(str(kind.name).lower() for kind in CONSTRAINT_KINDS if kind in kinds)


@dataclass
class AttitudeMpcConfig:
    """Horizon, weights and solver settings (prefix AMPC_); the bounds are the vehicle's own parameters.

    ``attitude`` (``MC_ROLLRATE_MAX``, ``MC_PITCHRATE_MAX``, ``MC_YAWRATE_MAX``) and ``thrust``
    (``MPC_TILTMAX_AIR``, ``MPC_THR_MIN``, ``MPC_THR_MAX``) are the configs that own those parameters;
    build with :meth:`from_values` so they come from the same parameter values.
    """

    horizon: int = param("AMPC_HORIZON", 12, 3, 60, "", "Prediction horizon (steps)", is_int=True)
    dt_s: float = param("AMPC_DT_S", 0.008, 0.002, 0.05, "s", "Prediction step")
    q_att_rp: float = param("AMPC_Q_ATT_RP", 60.0, 0.01, 1e4, "1/(rad^2 s)", "Weight on roll/pitch error")
    q_att_y: float = param("AMPC_Q_ATT_Y", 1.0, 0.01, 1e4, "1/(rad^2 s)", "Weight on yaw error")
    q_rate_rp: float = param(
        "AMPC_Q_RATE_RP", 0.3, 0.0, 1e3, "s/rad^2", "Weight on roll/pitch rate"
    )
    q_rate_y: float = param("AMPC_Q_RATE_Y", 0.05, 0.0, 1e3, "s/rad^2", "Weight on yaw rate")
    q_z: float = param("AMPC_Q_Z", 20.0, 0.01, 1e4, "1/(m^2 s)", "Weight on height error")
    q_w: float = param("AMPC_Q_W", 2.0, 0.0, 1e4, "s/m^2", "Weight on vertical speed error")
    r_acc_rp: float = param(
        "AMPC_R_ACC_RP", 1e-3, 1e-7, 10.0, "s^3/rad^2", "Weight on roll/pitch angular accel command"
    )
    r_acc_y: float = param(
        "AMPC_R_ACC_Y", 1e-2, 1e-7, 10.0, "s^3/rad^2", "Weight on yaw angular accel command"
    )
    r_thr: float = param(
        "AMPC_R_THR", 0.02, 1e-6, 100.0, "s^3/m^2", "Weight on specific thrust off the setpoint's"
    )
    max_iter: int = param("AMPC_MAX_ITER", 100, 5, 4000, "", "OSQP iteration budget per solve", is_int=True)
    eps: float = param("AMPC_EPS", 3e-3, 1e-6, 1e-1, "", "OSQP relative tolerance")
    attitude: AttitudeConfig = field(default_factory=AttitudeConfig)
    thrust: ThrustVectorConfig = field(default_factory=ThrustVectorConfig)

    @classmethod
    def from_values(cls, values: Mapping[str, float]) -> AttitudeMpcConfig:
        """The config from parameter values, its ``attitude`` and ``thrust`` limits included."""
        cfg = config_from_values(cls, values)
        cfg.attitude = config_from_values(AttitudeConfig, values)
        cfg.thrust = config_from_values(ThrustVectorConfig, values)
        return cfg


@dataclass(frozen=True)
class AttitudeMpcPlan:
    """The last solution: predicted rotation from the attitude at solve time (body FRD, rad) and body
    rates (rad/s), (N+1, 3); the planned thrust (N,) and torques (N, 3)."""

    rotation_frd_rad: np.ndarray
    rates_frd_rps: np.ndarray
    thrust_n: np.ndarray
    torque_frd_nm: np.ndarray


class AttitudeMpcController:
    """Attitude/thrust setpoint + estimate → thrust (N) and body torques (N m): eq (13) on OSQP."""

    def __init__(self, config: AttitudeMpcConfig, airframe: Airframe, allocation: AllocationConfig) -> None:
        self.config = cfg = config
        self.airframe = airframe
        self.n = int(cfg.horizon)
        if self.n < 2:
            raise ValueError(f"AMPC_HORIZON must be at least 2, got {self.n}")
        self.model = model = AttitudeModel.build(airframe, cfg.dt_s)
        self._scale = model.input_scale
        self._inertia = model.input_scale[1:]
        # Eq (10) in the model's units: u (m/s², rad/s²) = share_to_u @ (ω_i²/ω_max²), and back.
        self._share_to_u = model.wrench_per_share / self._scale[:, None]
        self._u_to_share = np.linalg.inv(self._share_to_u)
        att = cfg.attitude
        self.rate_max_rps = np.radians([att.rollrate_max_dps, att.pitchrate_max_dps, att.yawrate_max_dps])
        self.tilt_max_rad = math.radians(cfg.thrust.tilt_max_deg)
        self._f_min = cfg.thrust.thr_min * airframe.max_thrust_n / airframe.mass_kg
        self._f_max = cfg.thrust.thr_max * airframe.max_thrust_n / airframe.mass_kg
        self._share_min = allocation.cmd_min**2
        self._share_max = allocation.cmd_max**2
        self._idle_u = self._share_to_u @ np.full(4, self._share_min)
        # A thrust bound the motor bounds already imply (MPC_THR_MAX 1 is every motor at full speed) is
        # left out: with both at their bound at once the QP is degenerate and ADMM slow.
        full_u = self._share_to_u @ np.full(4, self._share_max)
        self._thrust_lo = self._f_min if self._f_min > self._idle_u[0] * (1.0 + 1e-9) else -math.inf
        self._thrust_hi = self._f_max if self._f_max < full_u[0] * (1.0 - 1e-9) else math.inf
        self._setup_qp()

        self._solves = 0
        self._failures = 0
        self._last_status = "not run"
        self._last_solve_time_s = 0.0
        self._last_iterations = 0
        self._last_active = ConstraintKind.NONE
        self._plan: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # solution, e, trim shares
        self._lag_time_us: int | None = None  # time of the lag estimate
        self._last_update_us: int | None = None  # time of the last update since a fresh start
        self.reset(EstimatedState(time_us=0), None)

    # ----------------------------------------------------------------------------------- QP structure
    def _setup_qp(self) -> None:
        """Build the QP once, in scaled variables: states ``x = dx · x̃``, motor shares
        ``s = s_trim + ds · ṽ``, slacks; afterwards only its vectors change."""
        cfg, n, nx, nu = self.config, self.n, STATES, INPUTS
        q_diag = np.zeros(nx)
        weights = (
            (cfg.q_z, cfg.q_w),
            (cfg.q_att_rp, cfg.q_rate_rp),
            (cfg.q_att_rp, cfg.q_rate_rp),
            (cfg.q_att_y, cfg.q_rate_y),
        )
        for ch, (q_pos, q_vel) in enumerate(weights):
            q_diag[state_index(ch, 0)] = q_pos * cfg.dt_s
            q_diag[state_index(ch, 1)] = q_vel * cfg.dt_s
        r_u = np.diag([cfg.r_thr, cfg.r_acc_rp, cfg.r_acc_rp, cfg.r_acc_y]) * cfg.dt_s
        # Scales: motor shares by half their range; each achieved input by what that half range gives
        # on its axis alone; rates by their bounds.
        self._ds = ds = 0.5 * (self._share_max - self._share_min)
        du = ds / np.abs(self._u_to_share).max(axis=0)
        dx = np.empty(nx)
        for ch in range(4):
            dx[state_index(ch, 0)] = _HEIGHT_SCALE_M if ch == 0 else 1.0
            dx[state_index(ch, 1)] = _SPEED_SCALE_MPS if ch == 0 else self.rate_max_rps[ch - 1]
            dx[state_index(ch, 2)] = du[ch]
        self._dx = dx
        g_s = self._share_to_u * ds  # model input per scaled share
        a_s = self.model.a * dx[None, :] / dx[:, None]
        b_s = (self.model.b / dx[:, None]) @ g_s
        q_s, r_s = q_diag * dx**2, g_s.T @ r_u @ g_s
        cost_scale = 1.0 / max(q_s.max(), np.diag(r_s).max())
        self._q_s, r_s = q_s * cost_scale, r_s * cost_scale
        self._terminal_s = p_n = terminal_weight(a_s, b_s, self._q_s, r_s)

        self._nxv = nx * (n + 1)  # state variables x̃_0..x̃_N
        self._bounded_steps = n + 1 - _FIRST_BOUNDED_STEP  # steps with rate and tilt rows
        self._u0 = self._nxv  # index of ṽ_0
        self._slack0 = self._nxv + nu * n
        n_slack = len(_RATE_STATES) + len(_TILT_STATES)
        nv = self._slack0 + n_slack
        p_mat = sp.block_diag(
            [
                sp.csc_matrix((nx, nx)),
                sp.kron(sp.eye(n - 1), sp.diags(self._q_s)),
                sp.csc_matrix(p_n),
                sp.kron(sp.eye(n), sp.csc_matrix(r_s)),
                _SOFT_WEIGHT * sp.eye(n_slack),
            ],
            format="csc",
        )
        self._q = np.zeros(nv)

        ax = sp.eye(self._nxv) - sp.kron(sp.eye(n + 1, k=-1), sp.csc_matrix(a_s))
        bu = -sp.kron(sp.vstack([sp.csc_matrix((1, n)), sp.eye(n)]), sp.csc_matrix(b_s))
        eq = sp.hstack([ax, bu, sp.csc_matrix((self._nxv, n_slack))])

        def soft_rows(part_indices: list[int], slack_first: int) -> sp.csc_matrix:
            """Rows (k, index, upper/lower) on x̃_2..x̃_N at ``part_indices``, one slack per index."""
            rows, cols, vals = [], [], []
            m = len(part_indices)
            for k in range(_FIRST_BOUNDED_STEP, n + 1):
                for j, idx in enumerate(part_indices):
                    r_up = 2 * (m * (k - _FIRST_BOUNDED_STEP) + j)
                    for r, s_sign in ((r_up, -1.0), (r_up + 1, 1.0)):
                        rows += [r, r]
                        cols += [nx * k + idx, self._slack0 + slack_first + j]
                        vals += [1.0, s_sign]
            return sp.csc_matrix((vals, (rows, cols)), shape=(2 * m * self._bounded_steps, nv))

        def input_rows(per_step: np.ndarray) -> sp.csc_matrix:
            """``per_step @ ṽ_k`` for k = 0..N-1."""
            m = n * len(per_step)
            zeros_x, zeros_s = sp.csc_matrix((m, self._nxv)), sp.csc_matrix((m, n_slack))
            return sp.hstack([zeros_x, sp.kron(sp.eye(n), sp.csc_matrix(per_step)), zeros_s])

        self._thrust_row_scale = du[0]
        blocks = {
            "eq": eq,
            "rate": soft_rows(_RATE_STATES, 0),
            "tilt": soft_rows(_TILT_STATES, len(_RATE_STATES)),
            "motor": input_rows(np.eye(nu)),
            "thrust": input_rows(g_s[:1] / du[0]),  # collective thrust, in units of its scale
            "slack": sp.hstack([sp.csc_matrix((n_slack, self._slack0)), sp.eye(n_slack)]),
        }
        a_mat = sp.vstack(list(blocks.values()), format="csc")
        starts = np.cumsum([0] + [blk.shape[0] for blk in blocks.values()])
        self._rows = {name: slice(int(starts[i]), int(starts[i + 1])) for i, name in enumerate(blocks)}
        # Constraint kinds by row range (contiguous, in CONSTRAINT_KINDS' order of the row blocks).
        self._kind_rows = [
            (self._rows["rate"], ConstraintKind.RATE),
            (self._rows["tilt"], ConstraintKind.TILT),
            (self._rows["motor"], ConstraintKind.MOTOR),
            (self._rows["thrust"], ConstraintKind.THRUST),
        ]
        m_rows = a_mat.shape[0]
        self._l = np.full(m_rows, -np.inf)
        self._u = np.full(m_rows, np.inf)
        self._l[self._rows["eq"]] = 0.0
        self._u[self._rows["eq"]] = 0.0
        self._l[self._rows["slack"]] = 0.0
        self._set_rate_bounds(self.rate_max_rps)
        # Views of the tilt rows' bounds, (bounded steps, roll/pitch, upper/lower row).
        self._tilt_u = self._u[self._rows["tilt"]].reshape(self._bounded_steps, 2, 2)
        self._tilt_l = self._l[self._rows["tilt"]].reshape(self._bounded_steps, 2, 2)
        # Prediction times, and the indices of the vertical states and of their linear cost.
        self._t_pred_s = np.arange(n + 1) * cfg.dt_s
        self._iz = nx * np.arange(n + 1) + state_index(0, 0)
        self._iw = nx * np.arange(n + 1) + state_index(0, 1)
        self._q_vertical = np.concatenate([self._iz[1:n], self._iw[1:n], nx * n + np.arange(3)])
        self._setup_warm_start(p_mat, eq, m_rows)
        self._solver = osqp.OSQP()
        self._solver.setup(
            p_mat,
            self._q,
            a_mat,
            self._l,
            self._u,
            warm_starting=True,
            polishing=False,
            verbose=False,
            eps_abs=_EPS_ABS,
            eps_rel=cfg.eps,
            rho=_RHO,
            scaling=0,
            max_iter=int(cfg.max_iter),
            check_termination=5,
            adaptive_rho_interval=25,  # iteration-based, never time-based: deterministic
        )

    def _setup_warm_start(self, p_mat: sp.csc_matrix, eq: sp.csc_matrix, m: int) -> None:
        """The QP's optimum without its inequality rows, primal and dual, as linear maps of what changes
        between solves: the scaled initial state and the vertical linear cost (the entries
        :attr:`_q_vertical` names). One sparse LU of the equality-constrained KKT system
        ``[P Aᵀ; A 0] [x; y] = [−q; b]`` (OSQP's sign convention), solved once per column.

        Without a vertical reference this is the LQR's solution (P_N is the Riccati solution, so the
        finite horizon has the infinite one's optimum: inputs ``−K x_k``); with one, the LQR plus the
        reference's feed-forward. Multipliers of every inequality row are zero.
        """
        nx, nv, n_eq = STATES, p_mat.shape[0], eq.shape[0]
        kkt = sp.bmat([[p_mat, eq.T], [eq, None]], format="csc")
        columns = len(self._q_vertical)
        rhs = np.zeros((nv + n_eq, nx + columns))
        rhs[nv + np.arange(nx), np.arange(nx)] = 1.0  # the initial-state rows: x̃_0 = x̂
        rhs[self._q_vertical, nx + np.arange(columns)] = -1.0
        solution = scipy.sparse.linalg.splu(kkt).solve(rhs)
        self._warm_x = solution[:nv]
        self._warm_y = np.zeros((m, nx + columns))
        self._warm_y[self._rows["eq"]] = solution[nv:]

    def _rate_bound_of(self, limit_frd_rps: np.ndarray | None) -> np.ndarray | None:
        """The planned rates' bound (rad/s) under a setpoint's limit: ``MC_*RATE_MAX`` where it is not
        tighter; None if the limit is not three finite numbers."""
        if limit_frd_rps is None:
            return self.rate_max_rps
        lim = np.abs(np.asarray(limit_frd_rps, dtype=float))
        if lim.shape != (3,) or not np.isfinite(lim).all():
            return None
        return np.minimum(lim, self.rate_max_rps)

    def _set_rate_bounds(self, rate_max_rps: np.ndarray) -> None:
        self._rate_bound_rps = rate_max_rps
        rows = self._rows["rate"]
        lim = np.tile(np.asarray(rate_max_rps, dtype=float) / self._dx[_RATE_STATES], self._bounded_steps)
        self._u[rows][0::2] = lim
        self._l[rows][1::2] = -lim

    # ----------------------------------------------------------------------------------- interface
    def reset(self, state: EstimatedState, last: TorqueThrustSetpoint | None) -> None:
        """Continue from ``last``, the command flown since this controller's last call (or flying now).

        If this controller ran within the last 20 ms, ``last`` replaces its own output as what was
        applied since then; otherwise the motors are taken to have reached ``last``. ``None`` (or a
        non-finite ``last``) starts from idle motors, as before takeoff.
        """
        self._continue_last = False
        self._rates_planned: np.ndarray | None = None  # the rates the last plan started from (rad/s)
        self._rates_held = False  # that plan started from the prediction, not the measurement
        applied = None if last is None else self._input_of(last)
        if applied is None:
            self._achieved = self._idle_u.copy()
            self._applied = self._idle_u.copy()
            self._lag_time_us = state.time_us
            self._last_update_us = None
            return
        ran = self._last_update_us
        if not (ran is not None and 0 <= state.time_us - ran <= _LAG_FRESH_US):
            self._achieved = applied.copy()
            self._lag_time_us = state.time_us
        self._applied = applied

    def applied(self, command: TorqueThrustSetpoint) -> None:
        """The command flown this step (this controller's or its fallback's); a non-finite one is
        ignored (the controller's own output stays the applied command)."""
        applied = self._input_of(command)
        if applied is not None:
            self._applied = applied

    def solver_stats(self) -> SolverStats:
        """Solves and failures since built, and the last solve with the kinds of bound it met."""
        return SolverStats(
            self._solves,
            self._failures,
            self._last_solve_time_s,
            self._last_iterations,
            self._last_status,
            kind_names(self._last_active),
        )

    def update(self, state: EstimatedState, setpoint: AttitudeThrustSetpoint) -> TorqueThrustSetpoint | None:
        """One control step at ``state.time_us``; None if it failed (non-finite input, not solved within
        the iteration budget). The setpoint's ``reference`` is the vertical reference (module text),
        its ``rate_max_frd_rps`` a tighter bound on the planned rates."""
        achieved_before, ran_us = self._achieved, self._last_update_us
        self._advance_lag(state.time_us)
        self._last_update_us = state.time_us
        q = _unit(state.quat_wxyz)
        qd = _unit(setpoint.quat_wxyz)
        measured = np.asarray(state.rates_frd_rps, dtype=float)
        thrust_sp_n = float(setpoint.thrust_n)
        rate_max = self._rate_bound_of(setpoint.rate_max_frd_rps)
        finite = bool(np.isfinite(measured).all()) and math.isfinite(thrust_sp_n)
        if q is None or qd is None or rate_max is None or not finite:
            return self._failed("non-finite input")
        rates = self._rates_to_plan_from(measured, state.time_us, ran_us, achieved_before)
        thrust_sp_n = max(thrust_sp_n, 0.0)
        if not np.array_equal(rate_max, self._rate_bound_rps):
            self._set_rate_bounds(rate_max)

        f_sp = min(max(thrust_sp_n / self.airframe.mass_kg, self._f_min), self._f_max)
        e = _rotation_vector(quat_multiply(quat_conjugate(q), qd))  # attitude error, body FRD (rad)
        trim_u = np.array([f_sp, *(np.cross(rates, self._inertia * rates) / self._inertia)])
        trim_s = self._u_to_share @ trim_u

        x0 = np.empty(STATES)
        x0[0:3] = (0.0, 0.0, self._achieved[0] - f_sp)
        for ax in range(3):
            i = state_index(ax + 1, 0)
            x0[i : i + 3] = (-e[ax], rates[ax], self._achieved[ax + 1] - trim_u[ax + 1])
        x0 /= self._dx
        self._l[:STATES] = x0
        self._u[:STATES] = x0

        roll_sp, pitch_sp, _ = euler_from_quat(qd)
        for ax, angle_sp in enumerate((roll_sp, pitch_sp)):
            scale = self._dx[_TILT_STATES[ax]]
            self._tilt_u[:, ax, 0] = (self.tilt_max_rad + _TILT_MARGIN_RAD - angle_sp) / scale
            self._tilt_l[:, ax, 1] = (-self.tilt_max_rad - _TILT_MARGIN_RAD - angle_sp) / scale
        mrows = self._rows["motor"]
        self._l[mrows] = np.tile((self._share_min - trim_s) / self._ds, self.n)
        self._u[mrows] = np.tile((self._share_max - trim_s) / self._ds, self.n)
        trows = self._rows["thrust"]
        self._l[trows] = (self._thrust_lo - f_sp) / self._thrust_row_scale
        self._u[trows] = (self._thrust_hi - f_sp) / self._thrust_row_scale
        self._vertical_cost(state, qd, f_sp, setpoint.reference)

        t0 = time.perf_counter()
        solver = self._solver
        solver.update(q=self._q, l=self._l, u=self._u)
        if not self._continue_last:  # else OSQP starts from its last solution (see the module text)
            given = np.concatenate((x0, self._q[self._q_vertical]))
            solver.warm_start(x=self._warm_x @ given, y=self._warm_y @ given)
        res = solver.solve(raise_error=False)
        info = res.info
        self._last_solve_time_s = time.perf_counter() - t0
        self._solves += 1
        self._last_iterations = int(info.iter)
        x = res.x
        finite = x is not None and bool(np.isfinite(x).all())
        if int(info.status_val) != int(osqp.SolverStatus.OSQP_SOLVED) or not finite:
            return self._failed(str(info.status))
        self._last_status = str(info.status)
        self._plan = (x.copy(), e, trim_s)  # the solver reuses its buffers
        self._last_active = self._active_kinds(res.y)
        self._continue_last = self._last_active != ConstraintKind.NONE
        shares = trim_s + self._ds * x[self._u0 : self._u0 + INPUTS]
        wrench = self.model.wrench_per_share @ shares
        rates = x[STATES + np.array(_RATE_STATES)] * self._dx[_RATE_STATES]  # planned at the next step
        return TorqueThrustSetpoint(state.time_us, wrench[1:].copy(), float(wrench[0]), rates)

    @property
    def reference_shape(self) -> ReferenceShape:
        """The reference horizon it reads (from the position loop, through the setpoint): a row every
        position step, past its prediction horizon by one step (it solves up to a step after the
        reference was sampled)."""
        dt_s = 1.0 / POSITION_RATE_HZ
        return ReferenceShape(dt_s, math.ceil(self.n * self.config.dt_s / dt_s - 1e-9) + 1)

    @property
    def last_plan(self) -> AttitudeMpcPlan | None:
        """The prediction of the last successful solve (None before the first)."""
        if self._plan is None:
            return None
        x, e, trim_s = self._plan
        n = self.n
        xs = x[: self._nxv].reshape(n + 1, STATES) * self._dx
        shares = x[self._u0 : self._slack0].reshape(n, INPUTS) * self._ds + trim_s
        wrench = shares @ self.model.wrench_per_share.T
        rot = xs[:, [state_index(ch, 0) for ch in (1, 2, 3)]] + e
        rates = xs[:, _RATE_STATES]
        return AttitudeMpcPlan(rot, rates, wrench[:, 0].copy(), wrench[:, 1:].copy())

    # ----------------------------------------------------------------------------------- internals
    def _vertical_cost(
        self, state: EstimatedState, qd: np.ndarray, f_sp: float, ref: ReferenceHorizon | None
    ) -> None:
        """Linear cost on z, w: zero (follow the thrust's implied path) or against ``ref``'s vertical."""
        q, n = self._q, self.n
        i_n = STATES * n
        q[self._iz] = 0.0
        q[self._iw] = 0.0
        q[i_n : i_n + 3] = 0.0
        target = None if ref is None else self._vertical_target(state, qd, f_sp, ref)
        if target is None:
            return
        tz = target[0] / self._dx[state_index(0, 0)]
        tw = target[1] / self._dx[state_index(0, 1)]
        q[self._iz[1:n]] = -self._q_s[state_index(0, 0)] * tz[1:n]
        q[self._iw[1:n]] = -self._q_s[state_index(0, 1)] * tw[1:n]
        p_v = self._terminal_s[0:3, 0:2]  # terminal weight's vertical rows against (z, w)
        q[i_n : i_n + 3] = -(p_v @ np.array([tz[n], tw[n]]))

    def _vertical_target(
        self, state: EstimatedState, qd: np.ndarray, f_sp: float, ref: ReferenceHorizon
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """``ref``'s z, w at the prediction times minus the thrust's implied path; None if unusable."""
        pos = np.asarray(ref.pos_ned_m, dtype=float)
        vel = np.asarray(ref.vel_ned_mps, dtype=float)
        rows = min(len(pos), len(vel))
        z_now = float(state.pos_ned_m[2])
        w_now = float(state.vel_ned_mps[2])
        if rows == 0 or not ref.dt_s > 0.0 or not (math.isfinite(z_now) and math.isfinite(w_now)):
            return None
        z_ref, w_ref = pos[:rows, 2], vel[:rows, 2]
        if not (np.isfinite(z_ref).all() and np.isfinite(w_ref).all()):
            return None
        t_in = np.arange(rows) * ref.dt_s
        t_out = self._t_pred_s + (state.time_us - ref.time_us) * 1e-6
        beyond = np.maximum(t_out - t_in[-1], 0.0)  # past the horizon's end: constant velocity
        zr = np.interp(t_out, t_in, z_ref) + beyond * w_ref[-1]
        wr = np.interp(t_out, t_in, w_ref)
        body_z_down = 1.0 - 2.0 * (qd[1] * qd[1] + qd[2] * qd[2])
        a_sp = GRAVITY_MPS2 - f_sp * body_z_down
        t = self._t_pred_s
        return zr - (z_now + w_now * t + 0.5 * a_sp * t * t), wr - (w_now + a_sp * t)

    def _active_kinds(self, y: np.ndarray) -> ConstraintKind:
        out = ConstraintKind.NONE
        for rows, kind in self._kind_rows:
            if np.abs(y[rows]).max() > ACTIVE_MULTIPLIER:
                out |= kind
        return out

    def _failed(self, status: str) -> None:
        self._rates_planned = None
        self._failures += 1
        self._last_status = status
        self._last_active = ConstraintKind.NONE
        self._continue_last = False

    def _input_of(self, command: TorqueThrustSetpoint) -> np.ndarray | None:
        """``command`` as the model's inputs u1..u4 (m/s², rad/s²); None if not finite."""
        torque = np.asarray(command.torque_frd_nm, dtype=float)[:3]
        if not (math.isfinite(command.thrust_n) and np.isfinite(torque).all()):
            return None
        return np.array([max(float(command.thrust_n), 0.0), *torque]) / self._scale

    def _rates_to_plan_from(
        self, measured: np.ndarray, time_us: int, ran_us: int | None, achieved_before: np.ndarray
    ) -> np.ndarray:
        """The body rates (rad/s) the plan starts from: the measurement, or, for one frame, the model's
        prediction from the last frame's rates and the torques achieved since, when the measurement
        is further from it than :data:`_RATE_JUMP_MAX_RPS` (an impulse from outside)."""
        previous, held = self._rates_planned, self._rates_held
        self._rates_held = False
        rates = measured
        fresh = ran_us is not None and 0 < time_us - ran_us <= _LAG_FRESH_US
        if previous is not None and fresh and not held:
            inertia = self._inertia
            gyroscopic = np.cross(previous, inertia * previous) / inertia
            alpha = 0.5 * (achieved_before[1:] + self._achieved[1:]) - gyroscopic
            predicted = previous + (time_us - ran_us) * 1e-6 * alpha
            if np.abs(measured - predicted).max() > _RATE_JUMP_MAX_RPS:
                rates, self._rates_held = predicted, True
        self._rates_planned = rates
        return rates

    def _advance_lag(self, time_us: int) -> None:
        """Move the achieved-input estimate through the motor lag to ``time_us``."""
        last, self._lag_time_us = self._lag_time_us, time_us
        if last is None:
            return
        dt_us = time_us - last
        if not 0 <= dt_us <= _GAP_MAX_US:
            self._achieved = self._applied.copy()
            return
        tau = self.model.motor_time_constant_s
        decay = math.exp(-dt_us * 1e-6 / tau) if tau > 0.0 else 0.0
        self._achieved = self._applied + (self._achieved - self._applied) * decay


def _unit(q: np.ndarray) -> np.ndarray | None:
    q = np.asarray(q, dtype=float)
    n = math.sqrt(float(q @ q)) if np.isfinite(q).all() else math.nan
    if not n > 1e-6:
        return None
    return q / n


def _rotation_vector(q: np.ndarray) -> np.ndarray:
    """Axis × angle (rad) of a unit quaternion, the short way round (angle ≤ π)."""
    if q[0] < 0.0:
        q = -q
    v = q[1:]
    s = math.sqrt(float(v @ v))
    if s < 1e-12:
        return 2.0 * v
    return v * (2.0 * math.atan2(s, q[0]) / s)
