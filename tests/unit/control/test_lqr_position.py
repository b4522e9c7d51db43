"""The LQR: the MPC's problem without its bounds, in closed form. Where no bound is active it commands
what the MPC commands; where one would bind, the MPC plans with it and the LQR only clips."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from autopilot.control import (
    Fallback,
    LqrPositionController,
    MpcConfig,
    MpcPositionController,
    PidPositionController,
)
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from flightkit.frames import GRAVITY_MPS2
from tests.unit.control.closed_loop import PointMassQuad, fly_position, hold, horizon, straight_leg

HOVER = np.array([0.0, 0.0, -5.0])
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


class SideBySide:
    """Flies the MPC; the LQR gets the same estimate, reference and applied command each step."""

    def __init__(self, config: MpcConfig) -> None:
        self.mpc, self.lqr = MpcPositionController(config), LqrPositionController(config)
        self.differences: list[float] = []  # max |MPC − LQR| over the axes per step, m/s²
        self.margins: list[float] = []  # how far the MPC's plan stayed inside its nearest bound, m/s²

    def update(self, state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint:
        flown, other = self.mpc.update(state, ref), self.lqr.update(state, ref)
        assert flown is not None and other is not None
        self.mpc.applied(flown)
        self.lqr.applied(flown)
        self.differences.append(float(np.abs(flown.acc_cmd_ned_mps2 - other.acc_cmd_ned_mps2).max()))
        plan, problem = self.mpc.last_plan, self.mpc.problem
        self.margins.append(
            min(
                float((plan.u_mps2 - problem.u_min).min()),
                float((problem.u_max - plan.u_mps2).min()),
                problem.du_first_max_mps2 - float(np.abs(plan.du_mps2[0, :2]).max()),
                problem.du_max_mps2 - float(np.abs(plan.du_mps2[1:, :2]).max()),
            )
        )
        return flown

    def reset(self, state: EstimatedState, last: AttitudeThrustSetpoint | None) -> None:
        self.mpc.reset(state, last)
        self.lqr.reset(state, last)


@pytest.mark.parametrize(("eps", "agree_mps2"), [(1e-3, 5e-3), (1e-6, 2e-4)])
def test_with_no_bound_active_lqr_and_mpc_command_the_same(eps: float, agree_mps2: float) -> None:
    # GIVEN a leg flown with preview, a heavier vehicle, drag and a steady push (observers at work)
    plant = PointMassQuad(
        pos=HOVER.copy(), mass_kg=0.9, drag_per_s=0.3, force_ned_n=np.array([0.3, -0.2, 0.0])
    )
    both = SideBySide(dataclasses.replace(MpcConfig(), eps=eps, max_iter=4000))
    # WHEN the MPC flies it and the LQR computes its command from the same inputs
    fly_position(both, plant, straight_leg(HOVER, [1.0, 0.5, -0.3], 2.0, 2.0), 8.0)
    # THEN no bound was active in any of the MPC's plans, and the commands agree to the QP's tolerance
    assert min(both.margins) > 0.1
    assert max(both.differences) < agree_mps2


def state_descending(vz_mps: float) -> EstimatedState:
    return EstimatedState(
        time_us=0, pos_ned_m=HOVER.copy(), vel_ned_mps=np.array([0.0, 0.0, vz_mps]), valid=True
    )


def test_where_a_bound_binds_later_the_mpc_plans_for_it_and_the_lqr_does_not() -> None:
    # GIVEN descending at 3 m/s towards a reference 1 m below: stopping needs more climb thrust than
    # the thrust bound gives, but not yet in the first step
    config = dataclasses.replace(MpcConfig(), eps=1e-6, max_iter=4000)
    mpc, lqr = MpcPositionController(config), LqrPositionController(config)
    state, ref = state_descending(3.0), horizon(hold(HOVER + [0.0, 0.0, 1.0]), 0)
    hover = AttitudeThrustSetpoint(0, LEVEL, 0.8 * GRAVITY_MPS2, np.zeros(3))
    for controller in (mpc, lqr):
        controller.reset(state, hover)
    # WHEN both compute the first command
    u_mpc, u_lqr = (c.update(state, ref).acc_cmd_ned_mps2[2] for c in (mpc, lqr))
    # THEN the MPC's plan reaches the climb bound later, so it brakes harder now than the LQR, whose
    # unconstrained command is inside the bounds (nothing was clipped)
    up_bound = mpc.problem.u_min[2]
    assert mpc.last_plan.u_mps2[:, 2].min() == pytest.approx(up_bound, abs=1e-3)
    assert up_bound + 0.5 < u_lqr < mpc.problem.u_max[2]
    assert u_mpc < u_lqr - 0.3


def test_the_lqr_command_is_clipped_at_the_mpc_bounds() -> None:
    # GIVEN a far target: the unconstrained optimum asks for far more than the vehicle can do (and the
    # nominal mass, so that the thrust vector realises the command as it is)
    lqr = LqrPositionController(dataclasses.replace(MpcConfig(), tau_mass_s=0.0))
    problem = lqr.problem
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    lqr.reset(state, None)
    ref = horizon(hold(HOVER + [100.0, -100.0, -50.0]), 0)
    u = lqr.update(state, ref).acc_cmd_ned_mps2
    # THEN the first move is the body-rate bound of one call horizontally, and the climb bound vertically
    np.testing.assert_allclose(u[:2], [problem.du_first_max_mps2, -problem.du_first_max_mps2], atol=1e-9)
    assert u[2] == pytest.approx(problem.u_min[2], abs=1e-9)
    assert lqr.solver_stats().active_constraints == ("du", "thrust")  # the clips that acted
    # AND held there, horizontally it stops at the tilt bound
    for i in range(1, 40):
        t_us = i * 20_000
        state = EstimatedState(time_us=t_us, pos_ned_m=HOVER.copy(), valid=True)
        u = lqr.update(state, horizon(hold(HOVER + [100.0, -100.0, -50.0]), t_us)).acc_cmd_ned_mps2
        lqr.applied(AttitudeThrustSetpoint(t_us, LEVEL, 0.0, u))
    np.testing.assert_allclose(u[:2], [problem.u_max[0], problem.u_min[1]], atol=1e-9)
    stats = lqr.solver_stats()
    assert (stats.solves, stats.failures, stats.last_status) == (40, 0, "closed form")
    assert stats.active_constraints == ("du", "tilt", "thrust")  # rate-clipped beyond the box, then boxed


def test_the_lqr_flies_a_leg_as_tightly_as_the_mpc() -> None:
    leg = straight_leg(HOVER, [1.0, 0.0, 0.0], 2.0, 2.0)
    errors = {}
    for name, cls in (("lqr", LqrPositionController), ("mpc", MpcPositionController)):
        ctl = Fallback(cls(), PidPositionController())
        trace = fly_position(ctl, PointMassQuad(pos=HOVER.copy(), drag_per_s=0.3), leg, 6.0)
        errors[name] = np.abs(trace.array("pos") - trace.array("ref_pos")).max()
        assert ctl.fallbacks == 0
    assert errors["lqr"] < 0.05
    assert errors["lqr"] == pytest.approx(errors["mpc"], abs=2e-3)


@pytest.mark.parametrize("field", ["pos_ned_m", "vel_ned_mps"])
def test_a_non_finite_estimate_is_flown_by_the_pid(field: str) -> None:
    ctl = Fallback(LqrPositionController(), PidPositionController())
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    getattr(state, field)[2] = np.nan
    sp = ctl.update(state, horizon(hold(HOVER), 0))
    assert np.isfinite(sp.acc_cmd_ned_mps2).all() and ctl.fallbacks == 1
    assert ctl.solver_stats().solves == 0
