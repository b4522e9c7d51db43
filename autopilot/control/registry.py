"""The autopilot's half of the controller registry: each name of :mod:`flightkit.controllers` → its build.

A registered controller is built as a :class:`FlightController`: a position controller (50 Hz), the
vehicle-level controller it flies with (250 Hz; the shared PID inner loop unless it replaces it), the
reference horizon it reads, and the composition that holds its online solver, if it has one (its
fallback counts and solve statistics are its diagnostics).

Adding a controller: its module in ``autopilot/control/``, its line in
``flightkit.controllers.CONTROLLERS`` (name, CTRL_TYPE, label, colour), and its line in :data:`BUILDS`
here: the config classes of its own parameters and the function that builds it from the parameter
values. Nothing else names it. A vehicle-level controller (one that outputs thrust and torques) is
built as ``Fallback(its_solver, cascade)`` for ``vehicle``, with a PID position loop.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from autopilot.control.allocation import AllocationConfig, ControlAllocator
from autopilot.control.attitude import AttitudeConfig, AttitudeController
from autopilot.control.fallback import Fallback
from autopilot.control.inner_loop import AttitudeRateCascade, InnerLoop
from autopilot.control.interface import (
    ControllerDiagnostics,
    PositionController,
    ReferenceShape,
    VehicleController,
)
from autopilot.control.lqr_position import LqrPositionController
from autopilot.control.mpc_attitude import AttitudeMpcConfig, AttitudeMpcController
from autopilot.control.mpc_position import MpcPositionController
from autopilot.control.mpc_problem import MpcConfig, PreviewController
from autopilot.control.pid_position import PidPositionConfig, PidPositionController
from autopilot.control.rate import RateConfig, RateController
from autopilot.control.thrust_vector import ThrustVectorConfig
from autopilot.paramspec import config_from_values
from flightkit.airframe import Airframe
from flightkit.controllers import controller_names


@dataclass(frozen=True)
class ControllerParts:
    """What a build gives: the two levels, the reference it reads, and where its solver is."""

    position: PositionController
    """Estimate + reference → attitude/thrust setpoint, 50 Hz."""
    vehicle: VehicleController
    """Estimate + attitude/thrust setpoint → thrust and torques, 250 Hz: the shared cascade, or a
    replacement composed with it as fallback."""
    reference: ReferenceShape
    """The reference horizon its position controller reads."""
    solver: Fallback | None = None
    """The composition (online solver, fallback) whose counts are its diagnostics; None if none."""


class FlightController:
    """One registered controller, built from the parameter values."""

    def __init__(self, name: str, parts: ControllerParts) -> None:
        self.name = name
        self.position = parts.position
        self.vehicle = parts.vehicle
        self.reference = parts.reference
        self.solver = parts.solver
        self._carried = (0, 0, 0)  # solves, failures, fallbacks of the instances it replaced
        self._no_solver = ControllerDiagnostics(name, None, 0, False)

    def carry_counts(self, previous: FlightController) -> None:
        """Continue the totals of ``previous`` (the instance a parameter change rebuilt this one from)."""
        d = previous.diagnostics()
        solves, failures = (d.solver.solves, d.solver.failures) if d.solver is not None else (0, 0)
        self._carried = (solves, failures, d.fallbacks)

    def diagnostics(self) -> ControllerDiagnostics:
        """Its counts since the autopilot started and its last solve."""
        solver = self.solver
        if solver is None:
            return self._no_solver
        solves, failures, fallbacks = self._carried
        stats = solver.solver_stats()
        if solves or failures:
            stats = dataclasses.replace(
                stats, solves=stats.solves + solves, failures=stats.failures + failures
            )
        return ControllerDiagnostics(self.name, stats, solver.fallbacks + fallbacks, solver.fallback_active)


Values = Mapping[str, float]
"""Parameter values by name."""
Build = Callable[[Values, Airframe, AttitudeRateCascade], ControllerParts]
"""Parameter values, the nominal airframe and the shared PID inner loop → the controller."""


@dataclass(frozen=True)
class ControllerBuild:
    """How the autopilot builds one registered controller."""

    configs: tuple[type, ...]  # config classes of its own parameters, in parameter-list order
    build: Build


def _pid_position(values: Values, airframe: Airframe) -> PidPositionController:
    thrust = config_from_values(ThrustVectorConfig, values)
    return PidPositionController(config_from_values(PidPositionConfig, values), thrust, airframe)


def _build_pid(values: Values, airframe: Airframe, cascade: AttitudeRateCascade) -> ControllerParts:
    pid = _pid_position(values, airframe)
    return ControllerParts(pid, cascade, pid.reference_shape)


def _preview(solver_class: type[PreviewController]) -> Build:
    """The build of a solver of the MPC's problem (the MPC, the LQR), with the PID cascade as fallback."""

    def build(values: Values, airframe: Airframe, cascade: AttitudeRateCascade) -> ControllerParts:
        thrust = config_from_values(ThrustVectorConfig, values)
        solver = solver_class(config_from_values(MpcConfig, values), thrust, airframe)
        position = Fallback(solver, _pid_position(values, airframe))
        return ControllerParts(position, cascade, solver.reference_shape, solver=position)

    return build


def _build_mpc_att(values: Values, airframe: Airframe, cascade: AttitudeRateCascade) -> ControllerParts:
    """The PID position loop; the attitude MPC as vehicle level, the PID inner loop its fallback; the
    reference as long as the MPC's horizon (the PID reads its row 0)."""
    pid = _pid_position(values, airframe)
    mpc = AttitudeMpcController(
        AttitudeMpcConfig.from_values(values), airframe, config_from_values(AllocationConfig, values)
    )
    vehicle = Fallback(mpc, cascade)
    return ControllerParts(pid, vehicle, mpc.reference_shape, solver=vehicle)


BUILDS: Mapping[str, ControllerBuild] = {
    "pid": ControllerBuild((PidPositionConfig,), _build_pid),
    "mpc": ControllerBuild((MpcConfig,), _preview(MpcPositionController)),
    "lqr": ControllerBuild((MpcConfig,), _preview(LqrPositionController)),
    "mpc-att": ControllerBuild((AttitudeMpcConfig,), _build_mpc_att),
}
"""One entry per name of flightkit.controllers.CONTROLLERS."""

if set(BUILDS) != set(controller_names()):
    raise RuntimeError(
        f"autopilot.control.registry: builds for {sorted(BUILDS)}, "
        f"registered controllers {controller_names()}"
    )

SHARED_CONFIGS: tuple[type, ...] = (ThrustVectorConfig, AttitudeConfig, RateConfig, AllocationConfig)
"""Config classes every controller flies with: the thrust vector (eq 17–18) and the inner loop."""

CONTROL_CONFIGS: tuple[type, ...] = (
    *dict.fromkeys(cls for name in controller_names() for cls in BUILDS[name].configs),
    *SHARED_CONFIGS,
)
"""Every config class of the control loops (rebuilt when one of their parameters changes)."""


def build_inner_loop(values: Values, airframe: Airframe) -> InnerLoop:
    """The PID inner loop (attitude P → rate PID) and the allocator, from the parameter values."""
    cascade = AttitudeRateCascade(
        AttitudeController(config_from_values(AttitudeConfig, values)),
        RateController(config_from_values(RateConfig, values), airframe),
    )
    return InnerLoop(cascade, ControlAllocator(config_from_values(AllocationConfig, values), airframe))


def build_controllers(
    values: Values, airframe: Airframe, cascade: AttitudeRateCascade
) -> dict[str, FlightController]:
    """Every registered controller, in CTRL_TYPE order, flying with ``cascade`` as inner loop."""
    builds = ((name, BUILDS[name].build) for name in controller_names())
    return {name: FlightController(name, build(values, airframe, cascade)) for name, build in builds}
