"""The controller registry and the two controller levels: every registered name builds, a solver's
fallback is a composition that counts, and a vehicle-level controller can replace the PID inner loop."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control import Fallback, PidPositionController, SolverStats
from autopilot.control.registry import (
    BUILDS,
    CONTROL_CONFIGS,
    SHARED_CONFIGS,
    build_controllers,
    build_inner_loop,
)
from autopilot.paramspec import specs_of
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, TorqueThrustSetpoint
from flightkit.airframe import load_airframe
from flightkit.controllers import (
    CONTROLLERS,
    UnknownControllerError,
    controller_info,
    controller_names,
    controller_of_type,
    ctrl_type_description,
)
from flightkit.frames import GRAVITY_MPS2, quat_from_euler
from tests.unit.control.closed_loop import RotationalPlant, hold, horizon

AF = load_airframe()
DEFAULTS = {spec.name: spec.default for cls in CONTROL_CONFIGS for spec in specs_of(cls)}
HOVER = np.array([0.0, 0.0, -5.0])


def test_names_and_ctrl_type_values_come_from_one_table() -> None:
    assert controller_names() == tuple(c.name for c in CONTROLLERS)
    for c in CONTROLLERS:
        assert controller_info(c.name) is c and controller_of_type(c.ctrl_type) is c
        assert f"{c.ctrl_type} = {c.label}" in ctrl_type_description()
    with pytest.raises(UnknownControllerError, match=r"unknown controller 'nope' \(known: pid, mpc"):
        controller_info("nope")
    with pytest.raises(UnknownControllerError, match="no controller has CTRL_TYPE 9"):
        controller_of_type(9)


def test_every_registered_controller_builds_and_its_parameters_are_listed() -> None:
    cascade = build_inner_loop(DEFAULTS, AF).cascade
    built = build_controllers(DEFAULTS, AF, cascade)
    assert list(built) == list(controller_names()) and set(BUILDS) == set(controller_names())
    assert CONTROL_CONFIGS[-len(SHARED_CONFIGS):] == SHARED_CONFIGS
    for name, controller in built.items():
        assert controller.name == name and set(BUILDS[name].configs) <= set(CONTROL_CONFIGS)
        state = EstimatedState(time_us=0, pos_ned_m=HOVER.copy(), valid=True)
        shape = controller.reference
        setpoint = controller.position.update(state, horizon(hold(HOVER), 0, shape.n + 1, dt_s=shape.dt_s))
        assert np.isfinite(setpoint.quat_wxyz).all() and setpoint.thrust_n > 0.0
        torque = controller.vehicle.update(state, setpoint)
        assert np.isfinite(torque.torque_frd_nm).all() and np.isfinite(torque.thrust_n)
        assert controller.diagnostics().name == name


def test_the_pid_reads_row_0_only_and_says_so() -> None:
    # the flight samples the reference with the flying controller's shape: for the PID one row
    pid = PidPositionController()
    assert (pid.reference_shape.n, pid.reference_shape.dt_s) == (0, 0.02)
    state = EstimatedState(time_us=0, pos_ned_m=HOVER + [0.3, -0.2, 0.1], valid=True)
    target = hold(HOVER + [1.0, 0.0, 0.0])
    one = pid.update(state, horizon(target, 0, rows=1))
    pid.reset(state, None)
    many = pid.update(state, horizon(target, 0, rows=21))
    np.testing.assert_array_equal(one.acc_cmd_ned_mps2, many.acc_cmd_ned_mps2)


def test_only_controllers_with_a_solver_report_solver_statistics() -> None:
    cascade = build_inner_loop(DEFAULTS, AF).cascade
    diagnostics = {n: c.diagnostics() for n, c in build_controllers(DEFAULTS, AF, cascade).items()}
    assert diagnostics["pid"].solver is None and diagnostics["pid"].fallbacks == 0
    assert diagnostics["mpc"].solver is not None and diagnostics["mpc"].solver.solves == 0


class FlakySolver:
    """A vehicle-level solver stub: a fixed hover thrust and zero torque, no answer on chosen steps."""

    def __init__(self, fails_at: set[int]) -> None:
        self.fails_at = fails_at
        self.step = 0
        self.applied_commands: list[TorqueThrustSetpoint] = []
        self.resets = 0

    def update(self, state: EstimatedState, setpoint: AttitudeThrustSetpoint) -> TorqueThrustSetpoint | None:
        self.step += 1
        if self.step in self.fails_at:
            return None
        return TorqueThrustSetpoint(state.time_us, np.zeros(3), setpoint.thrust_n, np.zeros(3))

    def applied(self, command: TorqueThrustSetpoint) -> None:
        self.applied_commands.append(command)

    def reset(self, state: EstimatedState, last: TorqueThrustSetpoint | None) -> None:
        self.resets += 1

    def solver_stats(self) -> SolverStats:
        return SolverStats(self.step, len(self.fails_at & set(range(self.step + 1))), 0.0, 0, "stub")


def test_a_vehicle_level_controller_replaces_the_inner_loop_and_falls_back_to_it() -> None:
    # GIVEN the inner loop with a vehicle-level solver composed with the PID cascade as its fallback
    loop = build_inner_loop(DEFAULTS, AF)
    solver = FlakySolver(fails_at={3, 4, 7})
    vehicle = Fallback(solver, loop.cascade)
    plant = RotationalPlant(AF)
    sp = AttitudeThrustSetpoint(0, quat_from_euler(0.1, 0.0, 0.0), AF.mass_kg * GRAVITY_MPS2)
    flown = []
    # WHEN it runs ten 250 Hz steps
    for i in range(10):
        out = loop.update(plant.state(i * 4000), sp, vehicle=vehicle)
        flown.append(not np.any(out.torque_sp.torque_frd_nm))  # the stub's zero torque
        assert all(0.0 <= c <= 1.0 for c in out.motors)
        plant.step(np.array(out.motors), 0.004)
    # THEN the solver flew its steps, the cascade (rolling towards 0.1 rad) the others, and every
    # command flown reached the solver; the fallback steps are counted
    assert flown == [True, True, False, False, True, True, False, True, True, True]
    assert vehicle.fallbacks == 3 and not vehicle.fallback_active
    assert len(solver.applied_commands) == 10
    assert vehicle.solver_stats().failures == 3
