"""What the flight core publishes each frame: one frozen :class:`FlightRecord` (PX4: its uORB outputs).

Telemetry, logs and tests read the record, never the core's parts (estimator, controllers, airframe).
Its fields follow :mod:`autopilot.topics` (simulated µs, units and frames in the names); the estimate
carries the validity flags and reset counters of PX4's ``vehicle_local_position``, as far as the EKF
can tell them.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.control.inner_loop import Motors
from autopilot.control.interface import ControllerDiagnostics
from autopilot.estimation.health import EkfHealth, EkfValidity
from autopilot.navigation.arming import VehicleHealth
from autopilot.topics import (
    AttitudeThrustSetpoint,
    BatterySample,
    EstimatedState,
    GnssFix,
    RateThrustSetpoint,
    ReferenceHorizon,
    TorqueThrustSetpoint,
)


@dataclass(frozen=True)
class EstimateRecord:
    """The published estimate with its validity, read as PX4's ``vehicle_local_position`` flags.

    The EKF validates position and velocity each as one 3-D quantity (GPS position, GPS velocity fused
    within ``EKF_NOAID_TOUT``), so ``z_valid`` equals ``xy_valid``, ``v_z_valid`` equals ``v_xy_valid``,
    and a reset moves all three axes (the xy and z counters count the same resets). It never resets
    its heading after the alignment, so there is no heading reset counter.
    """

    state: EstimatedState
    validity: EkfValidity

    @property
    def xy_valid(self) -> bool:
        """Horizontal position usable for control."""
        return self.validity.position_valid

    @property
    def z_valid(self) -> bool:
        """Vertical position usable for control."""
        return self.validity.position_valid

    @property
    def v_xy_valid(self) -> bool:
        """Horizontal velocity usable for control."""
        return self.validity.velocity_valid

    @property
    def v_z_valid(self) -> bool:
        """Vertical velocity usable for control."""
        return self.validity.velocity_valid

    @property
    def heading_valid(self) -> bool:
        """Attitude valid and the magnetometer heading neither timed out nor failing."""
        return self.validity.heading_valid

    @property
    def xy_reset_counter(self) -> int:
        """Position resets to a GPS fix (the first fix included)."""
        return self.validity.pos_resets

    @property
    def z_reset_counter(self) -> int:
        """The same resets as :attr:`xy_reset_counter`."""
        return self.validity.pos_resets

    @property
    def v_xy_reset_counter(self) -> int:
        """Velocity resets to a GPS fix (the first fix included)."""
        return self.validity.vel_resets

    @property
    def v_z_reset_counter(self) -> int:
        """The same resets as :attr:`v_xy_reset_counter`."""
        return self.validity.vel_resets


@dataclass(frozen=True)
class FlightRecord:
    """Everything the flight core produced in one 250 Hz frame (or holds since its last 50 Hz step)."""

    time_us: int  # the frame (HIL_SENSOR time_usec)
    armed: bool
    estimate: EstimateRecord
    health: VehicleHealth  # what the pre-arm checks and failsafes read this frame
    gps: GnssFix | None  # the newest fix received, geodetic as the receiver gave it
    reference: ReferenceHorizon | None  # sampled at the last 50 Hz step (rows as the controller reads)
    attitude_sp: AttitudeThrustSetpoint | None  # the position controller's output; None: not flying
    thrust_frac: float  # attitude_sp's thrust / the airframe's maximum (0 without a setpoint)
    rate_sp: RateThrustSetpoint | None  # the body rates the vehicle-level command is for
    torque_sp: TorqueThrustSetpoint | None  # u1 (N) and u2..u4 (N m), what the allocator got
    motors: Motors  # normalised 0…1, motors 1–4
    controller: str  # the flightkit.controllers name CTRL_TYPE selects
    diagnostics: tuple[ControllerDiagnostics, ...]  # every registered controller, in CTRL_TYPE order
    battery: BatterySample | None = None  # the plant's pack, newest reading; None: no battery reports
    frame_errors: int = 0  # frames (and GPS fixes) that raised since start: answered safe, then went on

    def diagnostics_of(self, name: str) -> ControllerDiagnostics:
        """The diagnostics of controller ``name`` (KeyError if it is not registered)."""
        for d in self.diagnostics:
            if d.name == name:
                return d
        raise KeyError(name)


@dataclass(frozen=True)
class EstimatorReport:
    """The estimator's health and its position variances (PX4: estimator_status), made on request
    (:meth:`autopilot.flight.FlightCore.estimator_report`), not every frame."""

    time_us: int
    health: EkfHealth
    pos_var_ned_m2: tuple[float, float, float]  # diagonal of the position covariance, NED (m²)
