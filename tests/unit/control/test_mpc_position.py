"""The linear MPC on OSQP: tracking, preview, offset-free action, constraints, fallback, switching.

It is flown as the registry builds it, ``Fallback(MpcPositionController, PidPositionController)``:
the composition's ``fallbacks`` count the steps the PID flew, the MPC's ``solve_failures`` the QPs it
could not solve.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control import Fallback, MpcConfig, MpcPositionController, PidPositionController
from autopilot.topics import EstimatedState
from flightkit.frames import GRAVITY_MPS2
from tests.unit.control.closed_loop import PointMassQuad, fly_position, hold, horizon, straight_leg

HOVER = np.array([0.0, 0.0, -5.0])
LEG = straight_leg(HOVER, [1.0, 0.0, 0.0], 2.0, 2.0)


def mpc_flown(config: MpcConfig | None = None) -> Fallback:
    """The MPC as the autopilot flies it: with the PID cascade flying the steps it cannot solve."""
    return Fallback(MpcPositionController(config), PidPositionController())


def finite(sp) -> bool:
    return bool(
        np.isfinite(sp.quat_wxyz).all()
        and math.isfinite(sp.thrust_n)
        and np.isfinite(sp.acc_cmd_ned_mps2).all()
    )


def test_hover_is_an_equilibrium() -> None:
    ctl = mpc_flown()
    trace = fly_position(ctl, PointMassQuad(pos=HOVER.copy()), hold(HOVER), 4.0)
    assert np.abs(trace.array("pos") - HOVER).max() < 1e-4
    assert trace.setpoints[-1].thrust_n == pytest.approx(0.8 * GRAVITY_MPS2, rel=1e-4)
    stats = ctl.solver_stats()
    assert ctl.fallbacks == 0 and stats.failures == 0 and stats.solves == len(trace.setpoints)
    assert stats.last_iterations > 0 and stats.last_solve_time_s > 0.0 and stats.last_status == "solved"


def test_position_step_settles_without_overshoot() -> None:
    trace = fly_position(mpc_flown(), PointMassQuad(pos=HOVER.copy()), hold(HOVER + [2.0, 0.0, 0.0]), 5.0)
    x, t = trace.array("pos")[:, 0], trace.array("t_s")
    assert t[np.argmax(x >= 1.8)] < 2.0
    assert x.max() < 2.04
    assert abs(x[-1] - 2.0) < 0.01


def test_straight_leg_is_tracked_better_than_by_the_pid() -> None:
    """Preview + the inner-loop model: on an accelerating leg the MPC's error is a fraction of the PID's."""
    errors = {}
    for name, ctl in (("pid", PidPositionController()), ("mpc", mpc_flown())):
        trace = fly_position(ctl, PointMassQuad(pos=HOVER.copy(), drag_per_s=0.3), LEG, 6.0)
        errors[name] = np.abs(trace.array("pos") - trace.array("ref_pos")).max()
    assert errors["mpc"] < 0.05
    assert errors["mpc"] < 0.5 * errors["pid"]


def test_preview_starts_the_manoeuvre_before_the_reference_moves() -> None:
    mpc, pid = MpcPositionController(), PidPositionController()
    ref = straight_leg(HOVER, [0.0, 1.0, 0.0], 2.0, 2.0, t_start_s=1.0)
    t_before = 0.9  # the reference is still at rest
    t_us = round(t_before * 1e6)
    state = EstimatedState(time_us=t_us, pos_ned_m=HOVER.copy(), valid=True)
    mpc.reset(state, None)
    assert mpc.update(state, horizon(ref, t_us)).acc_cmd_ned_mps2[1] > 0.1
    assert pid.update(state, horizon(ref, t_us)).acc_cmd_ned_mps2[1] == pytest.approx(0.0)


def test_disturbance_and_model_errors_leave_no_steady_offset() -> None:
    """Offset-free: heavier vehicle, other drag, a push by wind; the disturbance observer takes them up."""
    ctl = mpc_flown()
    plant = PointMassQuad(
        pos=HOVER.copy(), mass_kg=0.96, drag_per_s=0.1, force_ned_n=np.array([0.5, -0.4, 0.2])
    )
    trace = fly_position(ctl, plant, hold(HOVER), 8.0)
    assert np.abs(trace.array("pos")[-1] - HOVER).max() < 0.005
    assert ctl.fallbacks == 0


@dataclasses.dataclass
class BiasedVelocityQuad(PointMassQuad):
    """A point mass seen through an estimator whose velocity reads ``bias`` low but whose position is right
    (a navigation filter whose velocity is biased while the GPS keeps pulling its position along)."""

    bias_mps: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))

    def state(self, time_us: int) -> EstimatedState:
        state = super().state(time_us)
        state.vel_ned_mps = state.vel_ned_mps - self.bias_mps
        return state


@pytest.mark.parametrize(("tau_drift_s", "offset_m"), [(0.5, (0.0, 0.005)), (0.0, (0.02, 1.0))])
def test_a_biased_velocity_estimate_leaves_no_offset_with_the_drift_observer(tau_drift_s, offset_m) -> None:
    """GIVEN hover with a velocity estimate 0.1 m/s low on both horizontal axes WHEN the MPC holds the
    position THEN with the drift observer the position settles on the reference and the drift estimate
    equals the bias; without it an offset of about bias / position gain remains."""
    bias = np.array([0.1, -0.1, 0.0])
    ctl = mpc_flown(MpcConfig(tau_drift_s=tau_drift_s))
    mpc = ctl.primary
    trace = fly_position(ctl, BiasedVelocityQuad(pos=HOVER.copy(), bias_mps=bias), hold(HOVER), 10.0)
    error = np.abs(trace.array("pos")[-1] - HOVER)[:2].max()
    assert offset_m[0] <= error < offset_m[1]
    if tau_drift_s:
        np.testing.assert_allclose(mpc.observer.drift_mps, bias, atol=0.005)


def test_drift_stays_zero_on_a_consistent_estimate_through_a_manoeuvre() -> None:
    """Model errors during the accelerating part of a leg (the point mass is not the MPC's model) do not
    leak into the drift estimate: it measures the estimate, not the model."""
    ctl = mpc_flown()
    plant = PointMassQuad(pos=HOVER.copy(), drag_per_s=0.5, tau_att_s=0.2)
    drifts = []
    for i in range(round(6.0 * 50)):
        t_us = i * 20_000
        sp = ctl.update(plant.state(t_us), horizon(LEG, t_us))
        drifts.append(ctl.primary.observer.drift_mps.copy())
        for _ in range(5):
            plant.step(sp, 0.004)
    assert np.abs(np.array(drifts)).max() < 0.02


@pytest.mark.parametrize("mass_kg", [0.64, 0.96])
def test_mass_error_is_learnt_as_a_mass_not_left_as_a_disturbance(mass_kg) -> None:
    """GIVEN a vehicle 20 % lighter or heavier than the nominal 0.8 kg WHEN it hovers for 12 s THEN the
    mass estimate has taken the vertical disturbance over (so the horizontal gain is right again),
    and it still holds its position."""
    ctl = mpc_flown()
    mpc = ctl.primary
    trace = fly_position(ctl, PointMassQuad(pos=HOVER.copy(), mass_kg=mass_kg), hold(HOVER), 12.0)
    assert mpc.mass.ratio == pytest.approx(mass_kg / 0.8, rel=0.02)
    assert abs(mpc.observer.dist_mps2[2]) < 0.05 * abs(GRAVITY_MPS2 * (1 - 0.8 / mass_kg))
    assert np.abs(trace.array("pos")[-1] - HOVER).max() < 0.005
    nominal = mpc_flown(MpcConfig(tau_mass_s=0.0))
    fly_position(nominal, PointMassQuad(pos=HOVER.copy(), mass_kg=mass_kg), hold(HOVER), 12.0)
    assert nominal.primary.mass.ratio == 1.0


def test_solution_respects_acceleration_and_rate_constraints() -> None:
    """GIVEN a far target (every constraint active) THEN the plan stays inside the acceleration box and
    the Δu bounds (the body-rate constraint), and the first move is within one call's rate bound."""
    # no wall-clock budget (the default): a solve the shared machine delays must not fall back
    ctl = mpc_flown(MpcConfig(budget_ms=0.0))
    mpc = ctl.primary
    plant = PointMassQuad(pos=HOVER.copy())
    target = HOVER + [100.0, -100.0, -50.0]
    active: set[str] = set()
    for i in range(40):
        t_us = i * 20_000
        sp = ctl.update(plant.state(t_us), horizon(hold(target), t_us))
        active |= set(ctl.solver_stats().active_constraints)
        plan = mpc.last_plan
        assert plan is not None and ctl.fallbacks == 0
        tol = 1e-2  # OSQP stops at eps = 1e-3 on scaled residuals
        problem = mpc.problem
        assert (plan.u_mps2 >= problem.u_min - tol).all() and (plan.u_mps2 <= problem.u_max + tol).all()
        assert np.abs(plan.du_mps2[1:, :2]).max() <= problem.du_max_mps2 + tol
        assert np.abs(plan.du_mps2[0, :2]).max() <= problem.du_first_max_mps2 + tol
        for _ in range(5):
            plant.step(sp, 0.004)
    assert np.abs(plan.u_mps2[:, :2]).max() == pytest.approx(problem.u_max[0], abs=0.01)  # tilt bound reached
    assert plan.u_mps2[:, 2].min() == pytest.approx(problem.u_min[2], abs=0.01)  # thrust bound reached
    assert sp.thrust_n <= mpc.thrust_vector.thrust_max_n + 1e-9
    # AND the solves report every kind at its bound, the last one the box it rides (a hovering MPC none)
    assert active == {"tilt", "thrust", "du"}
    assert ctl.solver_stats().active_constraints == ("tilt", "thrust")
    hover = mpc_flown()
    fly_position(hover, PointMassQuad(pos=HOVER.copy()), hold(HOVER), 1.0)
    assert hover.solver_stats().active_constraints == ()


def test_rate_constraint_bounds_the_command_change_between_calls() -> None:
    # no wall-clock budget (the default): a solve the shared machine delays must not make the PID fly a step
    ctl = mpc_flown(MpcConfig(rate_max_dps=60.0, budget_ms=0.0))
    plant = PointMassQuad(pos=HOVER.copy())
    trace = fly_position(ctl, plant, hold(HOVER + [20.0, 0.0, 0.0]), 2.0)
    assert ctl.fallbacks == 0
    acc_x = np.array([sp.acc_cmd_ned_mps2[0] for sp in trace.setpoints])
    bound = GRAVITY_MPS2 * math.radians(60.0) / 50.0
    # the applied command is the thrust vector's produced acceleration, within a few % of the plan's
    assert np.abs(np.diff(acc_x)).max() <= bound * 1.1
    assert np.abs(np.diff(acc_x)).max() >= bound * 0.9


def test_short_or_coarser_reference_is_padded_or_resampled() -> None:
    mpc = MpcPositionController(MpcConfig(horizon=40))
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    short = horizon(LEG, 0, rows=21)  # 1 s of reference for a 2 s horizon
    assert finite(mpc.update(state, short))
    coarse = horizon(LEG, 20_000, rows=21)
    coarse.dt_s = 0.1
    state.time_us = 20_000
    assert finite(mpc.update(state, coarse)) and mpc.solve_failures == 0


def test_tiny_time_budget_falls_back_to_pid_and_counts_it() -> None:
    ctl = mpc_flown(MpcConfig(budget_ms=0.1, max_iter=4000, eps=1e-6))
    trace = fly_position(ctl, PointMassQuad(pos=HOVER.copy()), LEG, 2.0)
    assert ctl.primary.solve_failures > 0
    assert ctl.fallbacks >= ctl.primary.solve_failures
    assert all(finite(sp) for sp in trace.setpoints)
    assert np.abs(trace.array("pos") - trace.array("ref_pos")).max() < 0.2  # the PID flew it


def test_iteration_limit_falls_back_and_counts_it() -> None:
    ctl = mpc_flown(MpcConfig(max_iter=10, eps=1e-6))
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    sp = ctl.update(state, horizon(hold(HOVER + [5.0, 0.0, 0.0]), 0))
    stats = ctl.solver_stats()
    assert (stats.solves, stats.failures, ctl.fallbacks, ctl.fallback_active) == (1, 1, 1, True)
    assert "maximum iterations" in stats.last_status
    expected = PidPositionController().update(state, horizon(hold(HOVER + [5.0, 0.0, 0.0]), 0))
    np.testing.assert_allclose(sp.acc_cmd_ned_mps2, expected.acc_cmd_ned_mps2, atol=1e-9)


@pytest.mark.parametrize("field", ["pos_ned_m", "vel_ned_mps", "acc_ned_mps2"])
def test_nan_reference_falls_back_without_nan(field) -> None:
    ctl = mpc_flown()
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    ref = horizon(hold(HOVER), 0)
    getattr(ref, field)[5, 1] = np.nan
    assert finite(ctl.update(state, ref))
    assert ctl.fallbacks == 1 and ctl.solver_stats().failures == 0


def test_nan_yaw_keeps_the_current_heading() -> None:
    mpc = MpcPositionController()
    state = EstimatedState(
        time_us=0, pos_ned_m=HOVER.copy(), quat_wxyz=np.array([math.cos(0.3), 0, 0, math.sin(0.3)])
    )
    ref = horizon(hold(HOVER), 0)
    ref.yaw_rad[:] = np.nan
    sp = mpc.update(state, ref)
    np.testing.assert_allclose(sp.quat_wxyz, state.quat_wxyz, atol=1e-9)


@pytest.mark.parametrize("field", ["pos_ned_m", "vel_ned_mps"])
def test_nan_state_is_rejected_and_counted(field) -> None:
    ctl = mpc_flown()
    state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
    getattr(state, field)[2] = np.inf
    sp = ctl.update(state, horizon(hold(HOVER), 0))
    assert finite(sp) and ctl.fallbacks == 1 and ctl.solver_stats().solves == 0
    np.testing.assert_allclose(sp.quat_wxyz, [1, 0, 0, 0], atol=1e-12)


def _steady_flight(ctl, plant, duration_s: float = 6.0):
    return fly_position(ctl, plant, LEG, duration_s)


@pytest.mark.parametrize("direction", ["pid_to_mpc", "mpc_to_pid"])
def test_switch_in_steady_flight_is_bumpless(direction) -> None:
    """GIVEN steady flight on a leg with a disturbance WHEN the other controller takes over with
    reset(state, last) THEN the command moves by < 0.1 m/s² per step and tracking stays tight."""
    plant = PointMassQuad(
        pos=HOVER.copy(), mass_kg=0.9, drag_per_s=0.3, force_ned_n=np.array([0.3, 0.2, 0.0])
    )
    first, second = (PidPositionController(), mpc_flown())
    if direction == "mpc_to_pid":
        first, second = second, first
    before = _steady_flight(first, plant)
    last = before.setpoints[-1]
    t_us = round(6.0 * 50) * 20_000
    second.reset(plant.state(t_us), last)
    after = fly_position(second, plant, LEG, 2.0, t0_us=t_us)
    acc = np.array([last.acc_cmd_ned_mps2] + [sp.acc_cmd_ned_mps2 for sp in after.setpoints])
    assert np.abs(np.diff(acc, axis=0)).max() < 0.1
    assert np.abs(after.array("pos") - after.array("ref_pos")).max() < 0.05


def test_default_parameters_are_consistent() -> None:
    cfg = MpcConfig()
    assert cfg.horizon * cfg.dt_s >= 1.0
    mpc = MpcPositionController(dataclasses.replace(cfg))
    assert mpc.problem.u_max[0] == pytest.approx(GRAVITY_MPS2 * math.tan(math.radians(35.0)))
    assert mpc.problem.du_max_mps2 == pytest.approx(GRAVITY_MPS2 * math.radians(cfg.rate_max_dps) * cfg.dt_s)
