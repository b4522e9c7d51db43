"""The vehicle level at 250 Hz: attitude P → rate PID (or a controller that replaces them) → allocation.

:class:`AttitudeRateCascade` is PX4's inner loop as a :class:`VehicleController`; :class:`InnerLoop`
runs a vehicle-level controller (the cascade unless another is given) and the control allocation
(the inverse of eq 10) that turns its thrust and torques into four motor commands. The cascade is
always there: it flies when no other vehicle-level controller is chosen, it is the fallback of any
that is, and the allocator's saturation (anti-windup) and the ground contact (no integration) reach
its rate PID whoever flies. A setpoint's ``rate_max_frd_rps`` (the flight core sets
:data:`TOUCHDOWN_RATE_MAX_DPS` from touchdown until disarm) bounds the cascade's body-rate setpoint,
and whatever body rates another vehicle-level controller commands or plans.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from autopilot.control.allocation import AllocationResult, ControlAllocator
from autopilot.control.attitude import AttitudeController
from autopilot.control.interface import VehicleController
from autopilot.control.rate import RateController
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, TorqueThrustSetpoint

Motors = tuple[float, float, float, float]
"""Normalised motor commands 0…1, motors 1–4 (front, right, back, left)."""

TOUCHDOWN_RATE_MAX_DPS = 30.0
"""The largest body rate (deg/s, per axis) a controller may command with ground contact: a vehicle
standing on the ground that is told to turn fast tips over."""


class AttitudeRateCascade:
    """Attitude P → body-rate PID: attitude/thrust setpoint → torques and thrust (a VehicleController)."""

    def __init__(self, attitude: AttitudeController, rate: RateController) -> None:
        self.attitude = attitude
        self.rate = rate
        self.ground_contact = False
        """Input: the vehicle touches the ground, so the rate integrators hold (set before each update)."""

    def update(self, state: EstimatedState, setpoint: AttitudeThrustSetpoint) -> TorqueThrustSetpoint:
        """One 250 Hz step; the output carries the rate setpoint it is for, within the setpoint's
        ``rate_max_frd_rps`` if it has one."""
        rate_sp = self.attitude.update(state, setpoint)
        limit = setpoint.rate_max_frd_rps
        if limit is not None:
            rates = np.minimum(np.maximum(rate_sp.rates_frd_rps, -limit), limit)
            rate_sp = dataclasses.replace(rate_sp, rates_frd_rps=rates)
        torque = self.rate.update(state, rate_sp, integrate=not self.ground_contact)
        rates = rate_sp.rates_frd_rps
        return TorqueThrustSetpoint(torque.time_us, torque.torque_frd_nm, torque.thrust_n, rates)

    def reset(self, state: EstimatedState, last: TorqueThrustSetpoint | None) -> None:
        """Zero the rate integrators and derivative filter (the attitude P has no state)."""
        self.rate.reset()


@dataclass(frozen=True)
class InnerLoopOutput:
    """One step of the vehicle level: the controller's command and what the allocator made of it."""

    torque_sp: TorqueThrustSetpoint
    allocation: AllocationResult
    motors: Motors


class InnerLoop:
    """A vehicle-level controller, then the allocator; feeds the allocator's saturation back."""

    def __init__(self, cascade: AttitudeRateCascade, allocator: ControlAllocator) -> None:
        self.cascade = cascade
        self.allocator = allocator

    def update(
        self,
        state: EstimatedState,
        setpoint: AttitudeThrustSetpoint,
        ground_contact: bool = False,
        vehicle: VehicleController | None = None,
    ) -> InnerLoopOutput:
        """One 250 Hz step of ``vehicle`` (the cascade if None); ``ground_contact`` holds the cascade's
        integrators."""
        cascade = self.cascade
        cascade.ground_contact = ground_contact
        torque_sp = (vehicle or cascade).update(state, setpoint)
        allocation = self.allocator.allocate(torque_sp)
        cascade.rate.set_saturation(allocation.saturation_positive, allocation.saturation_negative)
        c = allocation.commands
        return InnerLoopOutput(torque_sp, allocation, (float(c[0]), float(c[1]), float(c[2]), float(c[3])))

    def reset(self, state: EstimatedState, vehicle: VehicleController | None = None) -> None:
        """A fresh start of ``vehicle`` (the cascade if None), e.g. at takeoff."""
        (vehicle or self.cascade).reset(state, None)
