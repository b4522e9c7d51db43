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
from autopilot.estimation.health import EkfHealth
from autopilot.navigation.arming import VehicleHealth
from autopilot.topics import (
    AttitudeThrustSetpoint,
    EstimatedState,
    GpsSample,
    RateThrustSetpoint,
    ReferenceHorizon,
    TorqueThrustSetpoint,
)


@dataclass(frozen=True)
class EstimateRecord:
    """The published estimate with its validity (PX4 ``vehicle_local_position``'s flags and counters).

    The EKF validates position and velocity each as one 3-D quantity (GPS position, GPS velocity fused
    within ``EKF_NOAID_TOUT``), so ``z_valid`` equals ``xy_valid``, ``v_z_valid`` equals ``v_xy_valid``,
    and a reset moves all three axes (the counters count the same resets). It never resets its heading
    after the alignment, so there is no heading reset counter.
    """

    state: EstimatedState
    xy_valid: bool  # horizontal position usable for control
    z_valid: bool  # vertical position usable for control
    v_xy_valid: bool  # horizontal velocity usable for control
    v_z_valid: bool  # vertical velocity usable for control
    heading_valid: bool  # attitude valid and the magnetometer heading neither timed out nor failing
    xy_reset_counter: int  # position resets to a GPS fix (the first fix included)
    z_reset_counter: int
    v_xy_reset_counter: int  # velocity resets to a GPS fix (the first fix included)
    v_z_reset_counter: int
    imu_ok: bool  # IMU samples arrive (not timed out)

    @classmethod
    def of(cls, state: EstimatedState, ekf: EkfHealth) -> EstimateRecord:
        """The record of ``state`` with the validity in ``ekf`` (the same instant's health)."""
        heading_ok = ekf.attitude_valid and not (ekf.mag.timed_out or ekf.mag.failing)
        return cls(
            state, ekf.position_valid, ekf.position_valid, ekf.velocity_valid, ekf.velocity_valid,
            heading_ok, ekf.pos_resets, ekf.pos_resets, ekf.vel_resets, ekf.vel_resets, not ekf.imu_timed_out,
        )


@dataclass(frozen=True)
class FlightRecord:
    """Everything the flight core produced in one 250 Hz frame (or holds since its last 50 Hz step)."""

    time_us: int  # the frame (HIL_SENSOR time_usec)
    armed: bool
    estimate: EstimateRecord
    health: VehicleHealth  # what the pre-arm checks and failsafes read this frame
    gps: GpsSample | None  # the newest fix received
    reference: ReferenceHorizon | None  # sampled at the last 50 Hz step (rows as the controller reads)
    attitude_sp: AttitudeThrustSetpoint | None  # the position controller's output; None: not flying
    thrust_frac: float  # attitude_sp's thrust / the airframe's maximum (0 without a setpoint)
    rate_sp: RateThrustSetpoint | None  # the body rates the vehicle-level command is for
    torque_sp: TorqueThrustSetpoint | None  # u1 (N) and u2..u4 (N m), what the allocator got
    motors: Motors  # normalised 0…1, motors 1–4
    controller: str  # the flightkit.controllers name CTRL_TYPE selects
    diagnostics: tuple[ControllerDiagnostics, ...]  # every registered controller, in CTRL_TYPE order

    def diagnostics_of(self, name: str) -> ControllerDiagnostics:
        """The diagnostics of controller ``name`` (KeyError if it is not registered)."""
        for d in self.diagnostics:
            if d.name == name:
                return d
        raise KeyError(name)
