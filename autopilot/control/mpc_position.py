"""Linear MPC position controller on OSQP (the paper's eq 14–15).

Each 50 Hz step solves :class:`autopilot.control.mpc_problem.TrackingProblem` (the three NED axes in
one sparse QP: the Δu-form model, previous input in the state, with the inner-loop lag, the tracking
cost with its Riccati terminal weight, and the bounds: thrust and tilt on u_k, the body-rate bound on
Δu_k). States and inputs are all decision variables (sparse form), the matrices are set up once, and
each step only the vectors change (initial state, disturbance, reference), warm-started from the last
solution.
Around the solve it is a :class:`autopilot.control.mpc_problem.PreviewController` (observers,
reference, thrust vector), as the LQR is: the two differ only in how the problem is solved.

A step has no answer (``update`` returns None, and the registry's :class:`Fallback` lets the PID
cascade fly it) when the QP is not solved to tolerance within ``LMPC_MAX_ITER`` iterations, takes
longer than ``LMPC_BUDGET_MS`` of wall time when that budget is set (off by default: a wall-clock
decision would make a lockstep flight depend on the machine's load), or the reference or estimate is
not finite; ``solve_failures`` counts the QPs not solved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from autopilot.control.interface import ACTIVE_MULTIPLIER, SolverStats
from autopilot.control.mpc_model import AUG_STATES
from autopilot.control.mpc_problem import MpcConfig, PreviewController
from autopilot.control.thrust_vector import ThrustVectorConfig
from flightkit.airframe import Airframe


@dataclass
class MpcPlan:
    """The last solved prediction (NED): u_k and Δu_k (N, 3); positions and velocities (N+1, 3)."""

    u_mps2: np.ndarray
    du_mps2: np.ndarray
    pos_m: np.ndarray
    vel_mps: np.ndarray


class MpcPositionController(PreviewController):
    """Linear MPC (implements :class:`Solver` at the position level: None when a step has no answer)."""

    def __init__(
        self,
        config: MpcConfig | None = None,
        thrust_config: ThrustVectorConfig | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        super().__init__(config, thrust_config, airframe)
        self._setup_qp()
        self.solves = 0
        self.solve_failures = 0
        self.last_solve_time_s = 0.0
        self.last_iterations = 0
        self.last_status = "not run"
        self.last_active: tuple[str, ...] = ()
        """Kinds of constraint active in the last solution (a row of the kind with a non-zero
        multiplier anywhere in the horizon); empty after a step without an answer."""
        self._plan_x: np.ndarray | None = None  # the last solution, unpacked by :attr:`last_plan`
        self._plan_pos = np.zeros(3)

    def _setup_qp(self) -> None:
        """OSQP set up once on the problem's matrices: the equality rows, then the bounds."""
        problem = self.problem
        a_mat = sp.vstack([problem.dynamics, problem.bound_rows], format="csc")
        self._l = np.concatenate([np.zeros(problem.n_eq), problem.bound_lo])
        self._u = np.concatenate([np.zeros(problem.n_eq), problem.bound_hi])
        self._solver = osqp.OSQP()
        self._solver.setup(
            sp.triu(problem.cost, format="csc"),
            problem.q,
            a_mat,
            self._l,
            self._u,
            warm_starting=True,
            polishing=False,
            verbose=False,
            eps_abs=self.config.eps,
            eps_rel=self.config.eps,
            max_iter=int(self.config.max_iter),
            check_termination=5,
            rho=0.3,  # rho: fewest iterations on the square flights (bench)
        )

    def solver_stats(self) -> SolverStats:
        """Solves and QPs not solved since built, and the last solve."""
        return SolverStats(
            self.solves,
            self.solve_failures,
            self.last_solve_time_s,
            self.last_iterations,
            self.last_status,
            self.last_active,
        )

    def _solve(self, u_prev: np.ndarray) -> np.ndarray | None:
        """The QP with this step's vectors; u_0 per axis, or None if not solved (counted)."""
        problem = self.problem
        n_eq = problem.n_eq
        self._l[:n_eq] = problem.b
        self._u[:n_eq] = problem.b

        self.solves += 1
        t0 = time.perf_counter()
        self._solver.update(q=problem.q, l=self._l, u=self._u)
        res = self._solver.solve(raise_error=False)
        elapsed_s = time.perf_counter() - t0
        info = res.info
        self.last_solve_time_s = elapsed_s
        self.last_iterations = int(info.iter)
        self.last_status = str(info.status)
        x = res.x
        ok = (
            int(info.status_val) == int(osqp.SolverStatus.OSQP_SOLVED)
            and (self.config.budget_ms <= 0.0 or elapsed_s <= self.config.budget_ms * 1e-3)
            and x is not None
            and np.isfinite(x).all()
        )
        if not ok:
            self.solve_failures += 1
            self.last_active = ()
            return None
        bound_y = res.y[n_eq:]
        self.last_active = tuple(
            kind for rows, kind in problem.bound_kinds if np.abs(bound_y[rows]).max() > ACTIVE_MULTIPLIER
        )
        self._plan_x = x.copy()  # the solver may reuse its solution buffer
        self._plan_pos[:] = problem.origin_ned_m
        return x[problem.u0_index].copy()

    @property
    def last_plan(self) -> MpcPlan | None:
        """The prediction of the last successful solve (None before the first)."""
        x = self._plan_x
        if x is None:
            return None
        problem = self.problem
        n, nz = problem.n, AUG_STATES
        xa = x.reshape(3, problem.n_axis_vars)
        z = xa[:, : problem.n_states].reshape(3, n + 1, nz)
        return MpcPlan(
            u_mps2=z[:, 1:, 3].T.copy(),
            du_mps2=xa[:, problem.n_states :].T.copy(),
            pos_m=z[:, :, 0].T + self._plan_pos,
            vel_mps=z[:, :, 1].T.copy(),
        )
