"""The attitude + vertical MPC, closed on the SITL plant (rigid body, motor lag, drag) at 250 Hz.

GIVEN a hovering vehicle WHEN the attitude MPC flies it THEN hover holds, steps are tracked within
the body-rate bounds, the motors stay within [idle, max], the bounds show in the diagnostics, an
over-budget solve is reported, and taking over from the PID inner loop is bumpless.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from autopilot.control import (
    AllocationConfig,
    AttitudeConfig,
    AttitudeController,
    ControlAllocator,
    RateController,
    wrench_from_commands,
)
from autopilot.control.mpc_attitude import AttitudeMpcConfig, AttitudeMpcController
from autopilot.control.thrust_vector import ThrustVectorConfig
from autopilot.paramspec import specs_of
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon, TorqueThrustSetpoint
from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2, euler_from_quat, quat_from_euler
from sitl.dynamics import PlantState, QuadrotorModel

AF = load_airframe()
ALLOC = AllocationConfig()
HOVER_N = AF.mass_kg * GRAVITY_MPS2
FRAME_US = 4000  # 250 Hz
RATE_MAX_RPS = np.radians([220.0, 220.0, 200.0])  # MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX
FORWARD = np.column_stack([wrench_from_commands(np.sqrt(np.eye(4)[i]), AF) for i in range(4)])
"""Eq (10) on the motor shares ω_i²/ω_max²: (thrust N, torques N m) = FORWARD @ shares."""

Setpoints = Callable[[float], AttitudeThrustSetpoint]


def attitude(roll_deg: float = 0.0, pitch_deg: float = 0.0, yaw_deg: float = 0.0) -> AttitudeThrustSetpoint:
    """That attitude with the thrust that holds height there."""
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    q = quat_from_euler(r, p, math.radians(yaw_deg))
    return AttitudeThrustSetpoint(0, q, HOVER_N / (math.cos(r) * math.cos(p)))


def step_at(t_step_s: float, before: AttitudeThrustSetpoint, after: AttitudeThrustSetpoint) -> Setpoints:
    return lambda t: after if t >= t_step_s else before


@dataclass
class Flight:
    """250 Hz samples of a closed-loop run."""

    t_s: list[float] = field(default_factory=list)
    euler_rad: list[tuple[float, float, float]] = field(default_factory=list)
    rates_rps: list[np.ndarray] = field(default_factory=list)
    down_m: list[float] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)
    shares: list[np.ndarray] = field(default_factory=list)  # ω_i²/ω_max² the setpoint asks for
    planned_rates_rps: list[np.ndarray] = field(default_factory=list)
    active: list[tuple[str, ...]] = field(default_factory=list)  # kinds of bound active, per solve

    def steps_with(self, kind: str) -> int:
        """Solves with ``kind`` ("rate", "motor", "tilt", "thrust") at its bound."""
        return sum(kind in kinds for kinds in self.active)

    def array(self, name: str) -> np.ndarray:
        return np.array(getattr(self, name))


class Vehicle:
    """The SITL rigid body + motors at 1 kHz, hovering at 5 m, seen through a perfect estimate."""

    def __init__(self, euler_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.model = QuadrotorModel(AF)
        self.allocator = ControlAllocator(ALLOC, AF)
        w = AF.hover_rotor_speed_radps
        q = quat_from_euler(*np.radians(euler_deg))
        self.state = PlantState(
            (0.0, 0.0, -5.0), quat_wxyz=tuple(q), rotor_speeds_radps=(w,) * 4, on_ground=False
        )
        self.time_us = 0

    def estimate(self) -> EstimatedState:
        s = self.state
        return EstimatedState(
            self.time_us, np.array(s.pos_ned_m), np.array(s.vel_ned_mps), np.array(s.quat_wxyz),
            np.array(s.rates_frd_rps), valid=True,
        )

    def apply(self, torque_sp: TorqueThrustSetpoint) -> np.ndarray:
        commands = self.allocator.allocate(torque_sp).commands
        for _ in range(4):
            self.state = self.model.step(self.state, tuple(commands), 0.001)
        self.time_us += FRAME_US
        return commands

    def fly(self, mpc: AttitudeMpcController, setpoints: Setpoints, duration_s: float) -> Flight:
        out = Flight()
        for _ in range(round(duration_s * 250)):
            t_s = self.time_us * 1e-6
            torque_sp = mpc.update(self.estimate(), setpoints(t_s))
            assert torque_sp is not None, mpc.solver_stats().last_status
            mpc.applied(torque_sp)
            out.active.append(mpc.solver_stats().active_constraints)
            out.shares.append(np.linalg.solve(FORWARD, [torque_sp.thrust_n, *torque_sp.torque_frd_nm]))
            plan = mpc.last_plan
            out.planned_rates_rps.append(np.abs(plan.rates_frd_rps).max(axis=0) if plan else np.zeros(3))
            out.commands.append(self.apply(torque_sp))
            out.t_s.append(t_s)
            out.euler_rad.append(euler_from_quat(np.array(self.state.quat_wxyz)))
            out.rates_rps.append(np.array(self.state.rates_frd_rps))
            out.down_m.append(self.state.pos_ned_m[2])
        return out


def mpc(**changes: float) -> AttitudeMpcController:
    return AttitudeMpcController(dataclasses.replace(AttitudeMpcConfig(), **changes), AF, ALLOC)


def started(controller: AttitudeMpcController, vehicle: Vehicle) -> AttitudeMpcController:
    """Take over a vehicle whose motors already spin at hover."""
    controller.reset(vehicle.estimate(), TorqueThrustSetpoint(0, np.zeros(3), HOVER_N))
    return controller


def test_hover_holds_and_every_solve_ends_at_the_first_check() -> None:
    vehicle = Vehicle()
    controller = started(mpc(), vehicle)
    flight = vehicle.fly(controller, lambda t: attitude(), 2.0)
    assert np.abs(flight.array("euler_rad")).max() < math.radians(0.01)
    assert np.abs(flight.array("down_m") + 5.0).max() < 1e-3
    d = controller.solver_stats()
    assert d.solves == 500 and d.failures == 0 and d.last_status == "solved"
    assert d.last_iterations == 5  # the LQR warm start is the optimum when nothing binds
    assert not any(flight.active) and d.active_constraints == ()


def test_an_attitude_step_is_tracked_within_the_rate_bounds_and_faster_than_the_pid() -> None:
    setpoints = step_at(0.1, attitude(), attitude(20.0, -10.0))
    vehicle = Vehicle()
    flight = vehicle.fly(started(mpc(), vehicle), setpoints, 1.0)
    euler, t = flight.array("euler_rad"), flight.array("t_s")
    assert abs(math.degrees(euler[-1, 0]) - 20.0) < 0.2 and abs(math.degrees(euler[-1, 1]) + 10.0) < 0.2
    assert math.degrees(euler[:, 0].max()) < 20.5  # no real overshoot
    assert (np.abs(flight.array("rates_rps")) <= RATE_MAX_RPS).all()
    t90_mpc = t[np.argmax(euler[:, 0] >= math.radians(18.0))] - 0.1

    pid_vehicle = Vehicle()
    att, rate = AttitudeController(), RateController(None, AF)
    roll = []
    for _ in range(250):
        est = pid_vehicle.estimate()
        pid_vehicle.apply(rate.update(est, att.update(est, setpoints(est.time_us * 1e-6))))
        roll.append(euler_from_quat(np.array(pid_vehicle.state.quat_wxyz))[0])
    t90_pid = t[np.argmax(np.array(roll) >= math.radians(18.0))] - 0.1
    assert t90_mpc < t90_pid


def test_motor_commands_stay_within_idle_and_max_in_an_aggressive_manoeuvre() -> None:
    setpoints = step_at(0.1, attitude(-30.0, 0.0, 0.0), attitude(35.0, 10.0, 30.0))
    vehicle = Vehicle((-30.0, 0.0, 0.0))
    controller = started(mpc(), vehicle)
    flight = vehicle.fly(controller, setpoints, 1.0)
    shares = flight.array("shares")
    tol = 5e-3  # the solver's relative tolerance
    assert shares.min() >= ALLOC.cmd_min**2 - tol and shares.max() <= ALLOC.cmd_max**2 + tol
    assert flight.steps_with("motor") > 0
    commands = flight.array("commands")
    assert commands.min() >= ALLOC.cmd_min and commands.max() <= ALLOC.cmd_max
    assert controller.solver_stats().failures == 0


def test_the_rate_bound_binds_in_an_aggressive_step_and_shows_in_the_diagnostics() -> None:
    setpoints = step_at(0.1, attitude(-35.0), attitude(35.0))
    flights, controllers = {}, {}
    for name, rate_max_dps in (("bounded", 220.0), ("unbounded", 1000.0)):
        vehicle = Vehicle((-35.0, 0.0, 0.0))
        cfg = dataclasses.replace(
            AttitudeMpcConfig(), attitude=AttitudeConfig(rollrate_max_dps=rate_max_dps)
        )
        controllers[name] = started(AttitudeMpcController(cfg, AF, ALLOC), vehicle)
        flights[name] = vehicle.fly(controllers[name], setpoints, 0.8)
    # Without the bound the same weights would roll faster than MC_ROLLRATE_MAX...
    assert np.abs(flights["unbounded"].array("rates_rps")[:, 0]).max() > 1.15 * RATE_MAX_RPS[0]
    assert flights["unbounded"].steps_with("rate") == 0
    # ...with it the plan rides the bound, and the vehicle stays within it (the soft bound gives way by
    # the solver's tolerance: 2.3 %)
    bounded = flights["bounded"]
    assert bounded.steps_with("rate") >= 10
    assert bounded.array("planned_rates_rps")[:, 0].max() <= 1.03 * RATE_MAX_RPS[0]
    assert np.abs(bounded.array("rates_rps")[:, 0]).max() <= 1.03 * RATE_MAX_RPS[0]
    assert abs(math.degrees(bounded.array("euler_rad")[-1, 0]) - 35.0) < 0.5


def test_a_setpoints_rate_limit_bounds_the_plan_and_without_it_the_limits_are_back() -> None:
    vehicle = Vehicle()
    controller = started(mpc(), vehicle)
    limit = math.radians(30.0)
    slow = dataclasses.replace(attitude(10.0, -10.0, 20.0), rate_max_frd_rps=np.full(3, limit))
    flight = vehicle.fly(controller, lambda t: slow, 0.6)
    assert flight.steps_with("rate") > 0
    assert flight.array("planned_rates_rps").max() <= 1.02 * limit
    fast = vehicle.fly(controller, lambda t: attitude(-10.0), 0.3)
    assert fast.array("planned_rates_rps").max() > 2.0 * limit
    # a limit that is not three finite numbers is no answer: the fallback flies that step
    bad = dataclasses.replace(attitude(), rate_max_frd_rps=np.array([limit, math.nan, limit]))
    assert controller.update(vehicle.estimate(), bad) is None
    assert controller.solver_stats().last_status == "non-finite input"


def test_a_solve_over_its_iteration_budget_is_reported_as_a_failure() -> None:
    vehicle = Vehicle((-35.0, 0.0, 0.0))
    controller = started(mpc(max_iter=5), vehicle)
    estimate = vehicle.estimate()
    assert controller.update(estimate, attitude(35.0, 10.0, 90.0)) is None  # the fallback flies it
    d = controller.solver_stats()
    assert d.failures == 1 and d.solves == 1
    assert "maximum iterations" in d.last_status and d.last_iterations == 5
    # The same problem within the default budget is solved.
    generous = started(mpc(), Vehicle((-35.0, 0.0, 0.0)))
    assert generous.update(estimate, attitude(35.0, 10.0, 90.0)) is not None
    assert generous.solver_stats().failures == 0


def test_taking_over_a_vehicle_rotating_beyond_the_bound_is_solved_within_the_budget() -> None:
    """228 deg/s roll, 115 deg/s pitch at the start: the next state's rates are the measurement's,
    whatever the command."""
    vehicle = Vehicle()
    vehicle.state = dataclasses.replace(vehicle.state, rates_frd_rps=tuple(np.radians([228.0, 115.0, 0.7])))
    controller = started(mpc(), vehicle)
    out = controller.update(vehicle.estimate(), attitude())
    assert out is not None, controller.solver_stats().last_status
    plan = controller.last_plan
    assert plan is not None and "motor" in controller.solver_stats().active_constraints  # braking hard
    assert np.all(np.diff(plan.rates_frd_rps[:, 0]) < 0.0)  # the roll rate falls at every step


def test_a_one_frame_rate_jump_is_an_impulse_the_plan_does_not_start_from() -> None:
    # GIVEN the MPC holding hover
    vehicle = Vehicle()
    controller = started(mpc(), vehicle)
    vehicle.fly(controller, lambda t: attitude(), 0.1)
    # WHEN one frame's estimate rolls at 150 deg/s (as the gyro's mean over a touchdown, the vehicle at
    # rest at its end) THEN the plan starts from the rates the model predicted
    jolted = vehicle.estimate()
    jolted.rates_frd_rps = np.radians([150.0, 0.0, 0.0])
    out = controller.update(jolted, attitude())
    assert out is not None and np.degrees(np.abs(controller.last_plan.rates_frd_rps[0])).max() < 1.0
    assert np.degrees(np.abs(out.rates_frd_rps)).max() < 5.0
    controller.applied(out)
    # AND WHEN the next frame says so again THEN it is taken: the plan starts from it
    jolted.time_us += FRAME_US
    assert controller.update(jolted, attitude()) is not None
    assert np.degrees(controller.last_plan.rates_frd_rps[0, 0]) == pytest.approx(150.0, abs=0.1)


def test_non_finite_input_is_a_failure() -> None:
    controller = mpc()
    bad = EstimatedState(0, quat_wxyz=np.array([math.nan, 0.0, 0.0, 0.0]))
    assert controller.update(bad, attitude()) is None
    d = controller.solver_stats()
    assert d.failures == 1 and d.solves == 0 and d.last_status == "non-finite input"


def test_taking_over_from_the_pid_inner_loop_is_bumpless() -> None:
    """The PID flies a held 15° roll; the MPC takes over from its last command without a jump."""
    sp = step_at(0.0, attitude(15.0), attitude(15.0))
    vehicle = Vehicle((15.0, 0.0, 0.0))
    att, rate = AttitudeController(), RateController(None, AF)
    for _ in range(250):
        est = vehicle.estimate()
        last = rate.update(est, att.update(est, sp(0.0)))
        before = vehicle.apply(last)
    pid_vehicle = copy.deepcopy(vehicle)
    pid_down = []
    for _ in range(125):
        est = pid_vehicle.estimate()
        pid_vehicle.apply(rate.update(est, att.update(est, sp(0.0))))
        pid_down.append(pid_vehicle.state.pos_ned_m[2])
    jumps = {}
    for name, given in (("with the last command", last), ("from scratch", None)):
        taking_over = copy.deepcopy(vehicle)
        controller = mpc()
        controller.reset(taking_over.estimate(), given)
        flight = taking_over.fly(controller, sp, 0.5)
        jumps[name] = (
            np.abs(flight.commands[0] - before).max(),
            np.abs(np.degrees(flight.array("euler_rad")[:, 0]) - 15.0).max(),
            np.abs(flight.array("down_m") - pid_down).max(),
        )
    cmd_jump, roll_dev_deg, height_dev_m = jumps["with the last command"]
    assert cmd_jump < 0.02 and roll_dev_deg < 0.1 and height_dev_m < 0.005
    assert jumps["from scratch"][0] > 0.05  # what bumpless avoids: the motors' lag state matters


def test_yaw_turns_the_short_way_across_180_degrees() -> None:
    vehicle = Vehicle((0.0, 0.0, 179.0))
    flight = vehicle.fly(started(mpc(), vehicle), lambda t: attitude(yaw_deg=-179.0), 2.0)
    yaw = np.degrees(flight.array("euler_rad")[:, 2])
    yaw_unwrapped = np.degrees(np.unwrap(np.radians(yaw)))
    assert yaw_unwrapped.max() < 181.5 and yaw_unwrapped.min() > 178.5
    assert abs(yaw_unwrapped[-1] - 181.0) < 0.2


def test_without_a_reference_the_vertical_follows_the_thrust_setpoint() -> None:
    vehicle = Vehicle()
    climb = AttitudeThrustSetpoint(0, quat_from_euler(0.0, 0.0, 0.0), HOVER_N + 0.8)  # 1 m/s² up
    flight = vehicle.fly(started(mpc(), vehicle), lambda t: climb, 1.0)
    thrust = np.array([FORWARD[0] @ s for s in flight.shares])
    assert thrust[-50:] == pytest.approx(HOVER_N + 0.8, abs=0.02)
    # It leads the motor lag: the first commands exceed the setpoint.
    assert thrust[:3].max() > HOVER_N + 0.8 + 0.1


def test_a_vertical_reference_is_tracked_by_the_mpc_itself() -> None:
    """The paper's altitude MPC: with the reference horizon, z follows it at hover thrust."""
    vehicle = Vehicle()
    rows = 21
    target = np.tile([0.0, 0.0, -5.5], (rows, 1))
    ref = ReferenceHorizon(0, 0.05, target, np.zeros((rows, 3)), np.zeros((rows, 3)), np.zeros(rows))
    controller = started(mpc(), vehicle)
    flight = vehicle.fly(controller, lambda t: dataclasses.replace(attitude(), reference=ref), 3.0)
    down = flight.array("down_m")
    assert abs(down[-1] + 5.5) < 0.01
    assert down.min() > -5.55  # overshoot under 5 cm
    assert controller.solver_stats().failures == 0


def test_parameters_are_data_and_the_limits_come_from_their_owners() -> None:
    names = [s.name for s in specs_of(AttitudeMpcConfig)]
    assert all(n.startswith("AMPC_") and len(n) <= 16 for n in names) and len(set(names)) == len(names)
    values = {"AMPC_HORIZON": 8, "MC_ROLLRATE_MAX": 150.0, "MPC_TILTMAX_AIR": 30.0}
    cfg = AttitudeMpcConfig.from_values(values)
    assert cfg.horizon == 8 and cfg.attitude.rollrate_max_dps == 150.0 and cfg.thrust.tilt_max_deg == 30.0
    controller = AttitudeMpcController(cfg, AF, ALLOC)
    assert controller.rate_max_rps[0] == pytest.approx(math.radians(150.0))
    assert controller.tilt_max_rad == pytest.approx(math.radians(30.0))
    assert ThrustVectorConfig().tilt_max_deg == 35.0  # the default the MPC shares


def test_the_command_carries_the_body_rates_it_plans_for_the_next_step() -> None:
    vehicle = Vehicle()
    controller = started(mpc(), vehicle)
    out = controller.update(vehicle.estimate(), attitude(10.0, -5.0))
    plan = controller.last_plan
    assert out is not None and plan is not None and out.rates_frd_rps is not None
    np.testing.assert_allclose(out.rates_frd_rps, plan.rates_frd_rps[1], atol=1e-12)
    assert out.rates_frd_rps[0] > 0.0 > out.rates_frd_rps[1]  # rolling right, pitching down
