"""LQR position controller: the MPC's problem without its bounds, solved in closed form, then clipped.

It solves :class:`autopilot.control.mpc_problem.TrackingProblem`, the position MPC's own problem (the
same Δu-form model, tracking cost, Riccati terminal weight, horizon and preview of the
reference), with the inequality rows removed: an equality-constrained QP
``min ½ xᵀ P x + qᵀ x s.t. A_eq x = b``, whose optimum is linear in the step's vectors::

    [P  A_eqᵀ] [x]   [−q]
    [A_eq  0 ] [λ] = [ b]      so   u_0 = G_q q + G_b b

with G the rows of the KKT matrix's inverse that give u_0 = z_1[3] per axis. G is computed once at
construction (one sparse LU factorisation of the KKT matrix); each step is two matrix-vector products.
With the Riccati terminal weight this is the infinite-horizon LQR, and through the horizon's
reference its finite-horizon preview feed-forward. The command is then clipped at the MPC's bounds:
Δu_0 horizontally at the body-rate bound, u_0 at the thrust and tilt box. Whenever no bound is active
in the MPC's solution the two give the same command (to the QP's tolerance), so MPC − LQR is what
planning with the constraints buys.

Observers, reference and output are the MPC's (:class:`autopilot.control.mpc_problem.PreviewController`);
it has no answer (None, the PID cascade flies the step) only when the estimate, the reference or the
result is not finite.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg

from autopilot.control.interface import SolverStats
from autopilot.control.mpc_problem import MpcConfig, PreviewController
from autopilot.control.thrust_vector import ThrustVectorConfig
from flightkit.airframe import Airframe

CLOSED_FORM = "closed form"
"""Its ``last_status`` after a step with an answer."""


class LqrPositionController(PreviewController):
    """Closed-form, clipped solution of the MPC's problem (implements :class:`Solver`)."""

    def __init__(
        self,
        config: MpcConfig | None = None,
        thrust_config: ThrustVectorConfig | None = None,
        airframe: Airframe | None = None,
    ) -> None:
        super().__init__(config, thrust_config, airframe)
        problem = self.problem
        self._gain_q, self._gain_b = _u0_gains(problem.cost, problem.dynamics, problem.u0_index)
        # Δu_0's bound per axis: the body-rate bound horizontally, none vertically (as in the MPC).
        self._du_max = np.array([problem.du_first_max_mps2, problem.du_first_max_mps2, np.inf])
        self.solves = 0
        self.failures = 0
        self.last_solve_time_s = 0.0
        self.last_status = "not run"
        self.last_active: tuple[str, ...] = ()
        """Kinds of constraint whose clip changed the last command ("du", then the box: "tilt"
        horizontally, "thrust" vertically); empty after a step without an answer."""

    def solver_stats(self) -> SolverStats:
        """Steps computed and steps with a non-finite result since built, and the last step."""
        return SolverStats(
            self.solves, self.failures, self.last_solve_time_s, 0, self.last_status, self.last_active
        )

    def _solve(self, u_prev: np.ndarray) -> np.ndarray | None:
        """The unconstrained optimum's u_0: its change from ``u_prev`` clipped, then u_0 at the box."""
        problem = self.problem
        self.solves += 1
        t0 = time.perf_counter()
        u_opt = self._gain_q @ problem.q + self._gain_b @ problem.b
        du = np.minimum(np.maximum(u_opt - u_prev, -self._du_max), self._du_max)
        u_rate = u_prev + du
        u0 = np.minimum(np.maximum(u_rate, problem.u_min), problem.u_max)
        self.last_solve_time_s = time.perf_counter() - t0
        if not np.isfinite(u0).all():
            self.failures += 1
            self.last_status = "not finite"
            self.last_active = ()
            return None
        self.last_status = CLOSED_FORM
        boxed = u0 != u_rate
        rate_clipped = bool((du != u_opt - u_prev).any())
        clipped = {"du": rate_clipped, "tilt": bool(boxed[:2].any()), "thrust": bool(boxed[2])}
        self.last_active = tuple(kind for kind, hit in clipped.items() if hit)
        return u0


def _u0_gains(
    cost: sp.spmatrix, dynamics: sp.spmatrix, u0_index: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(G_q, G_b), each (3, ·): u_0 = G_q q + G_b b at the optimum of ``½ xᵀ P x + qᵀ x, A_eq x = b``."""
    n_vars, n_eq = cost.shape[0], dynamics.shape[0]
    kkt = sp.bmat([[cost, dynamics.T], [dynamics, None]], format="csc")
    unit = np.zeros((n_vars + n_eq, len(u0_index)))
    unit[u0_index, np.arange(len(u0_index))] = 1.0
    # The KKT matrix is symmetric, so the rows of its inverse picking u_0 are its solves for unit vectors.
    rows = scipy.sparse.linalg.splu(kkt).solve(unit).T
    return -rows[:, :n_vars], rows[:, n_vars:].copy()
