"""The interfaces of the two controller levels, and of a controller that solves online.

**Position level**, 50 Hz on simulated time (:class:`PositionController`): each call gets the estimate
and the time-parametrised reference (row 0 = now, rows spaced ``ref.dt_s``) and returns the attitude
and collective thrust the vehicle level should track.

**Vehicle level**, 250 Hz (:class:`VehicleController`): the estimate and that attitude/thrust
setpoint (the attitude and altitude reference of the position loop) → collective thrust u1 (N) and
body torques u2..u4 (N m), eq 10's inputs, which the allocator turns into motor commands. The PID
inner loop (attitude P → rate PID) is one; an MPC on the rotational and vertical dynamics may replace
it (with the PID inner loop as its fallback).

``reset`` prepares a controller to take over: given the last command the vehicle flew (from whichever
controller), its first output continues from it without a jump; ``last=None`` starts from scratch
(e.g. before takeoff).

A controller that solves an optimisation online is a :class:`Solver`: its ``update`` returns None
when it has no usable answer this step (a solve not converged, a non-finite input), and a
:class:`autopilot.control.fallback.Fallback` composes it with a controller that flies such steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, TypeVar

from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon, TorqueThrustSetpoint

Target = TypeVar("Target", contravariant=True)
"""What a controller tracks: a ReferenceHorizon (position level) or an AttitudeThrustSetpoint (vehicle)."""
Command = TypeVar("Command")
"""What it outputs: an AttitudeThrustSetpoint (position level) or a TorqueThrustSetpoint (vehicle)."""


class Controller(Protocol[Target, Command]):
    """A controller of either level: estimate + target → command."""

    def update(self, state: EstimatedState, target: Target) -> Command:
        """One control step at ``state.time_us``; never returns NaN."""
        ...

    def reset(self, state: EstimatedState, last: Command | None) -> None:
        """Bumpless take-over from ``last`` (the command flown so far), or a fresh start if ``None``."""
        ...


class PositionController(Controller[ReferenceHorizon, AttitudeThrustSetpoint], Protocol):
    """A 50 Hz position controller: estimate + reference horizon → attitude/thrust setpoint."""


class VehicleController(Controller[AttitudeThrustSetpoint, TorqueThrustSetpoint], Protocol):
    """A 250 Hz vehicle-level controller: estimate + attitude/thrust setpoint → thrust and torques.

    Its output's ``rates_frd_rps`` says which body rates the command is for (ATTITUDE_TARGET shows them).
    """


ACTIVE_MULTIPLIER = 1e-7
"""An OSQP solution's bound row is active when its multiplier's magnitude exceeds this: ADMM leaves the
multipliers of rows inside their bounds at zero (to rounding)."""


@dataclass(frozen=True)
class SolverStats:
    """An online solver's counts since it was built, and its last solve."""

    solves: int  # solves attempted
    failures: int  # solves without a usable answer (not converged, over budget, non-finite)
    last_solve_time_s: float  # wall time of the last solve (0 before the first)
    last_iterations: int
    last_status: str  # the solver's own word for the last outcome ("solved", "maximum iterations …")
    active_constraints: tuple[str, ...] = ()
    """Kinds of constraint active in the last step's answer (names of
    :data:`flightkit.solves.CONSTRAINT_KINDS`); empty when none was, or the step had no answer."""


class Solver(Protocol[Target, Command]):
    """A controller that may have no answer in a step (then a fallback flies it)."""

    def update(self, state: EstimatedState, target: Target) -> Command | None:
        """One step; None when this step has no usable answer."""
        ...

    def applied(self, command: Command) -> None:
        """The command flown this step (its own or the fallback's): what the next step continues from."""
        ...

    def reset(self, state: EstimatedState, last: Command | None) -> None:
        """Bumpless take-over from ``last``, or a fresh start if ``None``."""
        ...

    def solver_stats(self) -> SolverStats:
        """Counts and the last solve."""
        ...


@dataclass(frozen=True)
class ReferenceShape:
    """The reference horizon a position controller reads: rows k = 0…n at k·dt_s."""

    dt_s: float
    n: int


@dataclass(frozen=True)
class ControllerDiagnostics:
    """How a registered controller has been doing, totals since the autopilot started."""

    name: str  # its flightkit.controllers name
    solver: SolverStats | None  # its online solver's counts; None: it has none (the PID cascade)
    fallbacks: int  # steps its fallback flew instead of the solver
    fallback_active: bool  # the fallback flew its last step
