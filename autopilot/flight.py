"""The flight core: estimator, commander and control loops run frame by frame on simulated time.

No sockets: :class:`autopilot.hil.HilLink` hands it every IMU frame and sends its motor commands
back. Per 250 Hz IMU frame:

1. EKF prediction, then the GPS / baro / magnetometer updates that arrived with the frame (GPS fixes
   placed in the local frame by :class:`~autopilot.estimation.origin.LocalOrigin`, whose origin the
   commander is told);
2. at 50 Hz: commander (modes, mission, land detector, failsafes), the reference horizon the flying
   controller reads, and its position controller (an attitude + thrust setpoint);
3. the inner loop: the controller's vehicle level (the PID cascade attitude P → rate PID, or one that
   replaces it) → control allocation (the inverse of eq 10) → four motor commands;
4. the frame's outputs are published as :attr:`FlightCore.record`, a frozen
   :class:`autopilot.records.FlightRecord` (made at its first read after the frame, so frames nobody
   reads cost nothing; it holds that frame's values whenever it is read).

The controller is the registered one (:mod:`flightkit.controllers`, built by
:mod:`autopilot.control.registry`) that ``CTRL_TYPE`` selects. Inputs are set, not pulled: the app
sets the link state (:meth:`FlightCore.set_link_state`) before each frame and hands over parameter
changes (:meth:`FlightCore.apply_parameters`).

Disarmed: motors 0. Armed on the ground (before a launch, after a touchdown): motors at idle and
the controllers held in reset, so nothing winds up before liftoff.

No stalls. A frame that raises (estimator, commander, controller, allocation: anything in it) is
still answered, with the failsafe's motors: 0 when disarmed, idle when armed on the ground, and in
the air the last motor commands a frame computed, held (a zero-order hold: one lost frame is 4 ms the
vehicle cannot feel). If frames keep failing in the air for :data:`FAILING_FRAMES_TERMINATE_US`, no
controller flies the vehicle any more: flight termination, as the attitude failure detector's
(:meth:`~autopilot.navigation.commander.Commander.terminate`: disarmed in the air, motors 0). Each
failure is counted (:attr:`FlightRecord.frame_errors`; a GPS fix that fails to be placed counts too
and is dropped), logged with its traceback at the 1st, 2nd, 4th … time, and handed to ``on_events``
as a :class:`~autopilot.navigation.events.FrameFailed` (the app sends it as a STATUSTEXT held back
when repeated); the next frame runs as usual. :meth:`FlightCore.restart` starts the estimator, the
50 Hz schedule, the controllers and the commander over when the plant restarts.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np

from autopilot.control.inner_loop import TOUCHDOWN_RATE_MAX_DPS, Motors
from autopilot.control.interface import ControllerDiagnostics
from autopilot.control.pid_position import POSITION_RATE_HZ
from autopilot.control.registry import CONTROL_CONFIGS, FlightController, build_controllers, build_inner_loop
from autopilot.estimation.config import EkfConfig
from autopilot.estimation.ekf import NavigationEkf
from autopilot.estimation.origin import LocalOrigin
from autopilot.navigation.arming import VehicleHealth
from autopilot.navigation.commander import Commander
from autopilot.navigation.config import (
    SAFETY_CONFIG_CLASSES,
    LandDetectorConfig,
    NavigationConfig,
    SafetyConfig,
)
from autopilot.navigation.events import Event, FrameFailed, Severity, StatusText
from autopilot.paramspec import config_from_values, specs_of
from autopilot.records import EstimateRecord, EstimatorReport, FlightRecord
from autopilot.solve_log import SolveLog
from autopilot.topics import (
    AttitudeThrustSetpoint,
    BaroSample,
    BatterySample,
    EstimatedState,
    GnssFix,
    GpsSample,
    ImuSample,
    MagSample,
    RateThrustSetpoint,
    ReferenceHorizon,
    TorqueThrustSetpoint,
)
from flightkit.airframe import Airframe
from flightkit.frames import euler_from_quat, quat_from_euler
from flightkit.simclock import RateSchedule
from flightkit.solves import SolveReport

log = logging.getLogger("autopilot.flight")

SENSOR_TIMEOUT_US = 1_000_000  # a sensor silent this long (sim time) counts as missing
_CONTROL_PARAMS = {spec.name for cls in CONTROL_CONFIGS for spec in specs_of(cls)}
_NAVIGATION_PARAMS = {spec.name for cls in (NavigationConfig, LandDetectorConfig) for spec in specs_of(cls)}
_SAFETY_PARAMS = {spec.name for cls in SAFETY_CONFIG_CLASSES for spec in specs_of(cls)}

_MOTORS_OFF: Motors = (0.0, 0.0, 0.0, 0.0)
_TOUCHDOWN_RATES_RPS = np.radians(np.full(3, TOUCHDOWN_RATE_MAX_DPS))
_TOUCHDOWN_RATES_RPS.flags.writeable = False
FAILING_FRAMES_TERMINATE_US = 200_000
"""Frames failing in a row in the air for this long (simulated µs, 50 frames) end in flight termination."""


class _FrameEnd(NamedTuple):
    """What a frame's record takes from parts that may change between frames (commands, GPS fixes,
    parameter changes arrive between them)."""

    time_us: int
    health: VehicleHealth
    gps: GnssFix | None
    armed: bool
    controller: str
    diagnostics: tuple[ControllerDiagnostics, ...]


class FlightCore:
    """Estimation, navigation and control of one vehicle (the app's ``hil.FrameHandler`` runs its frames)."""

    def __init__(self, values: Mapping[str, float], airframe: Airframe) -> None:
        self._airframe = airframe
        self.commander = Commander(
            config_from_values(NavigationConfig, values), config_from_values(LandDetectorConfig, values)
        )
        self.commander.set_safety_config(SafetyConfig.from_values(values))
        self.on_events: Callable[[list[Event]], None] = lambda events: None
        self._gcs_link_ok = True
        self._offboard_signal_ok = False
        self._frame_errors = 0
        self._failing_since_us: int | None = None  # the first of the frames failing in a row now
        self._solve_log = SolveLog()
        self._start_estimation(values)
        self._build_controllers(values)
        self._frame = self._frame_end(0, self._health(self._state))
        self._record: FlightRecord | None = None

    def _start_estimation(self, values: Mapping[str, float]) -> None:
        """The estimator, its origin and everything taken from the sensors or computed from the estimate,
        as before the first frame."""
        ekf_config = config_from_values(EkfConfig, values)
        self._ekf = NavigationEkf(ekf_config)
        self._origin = LocalOrigin(ekf_config)
        self._state = EstimatedState(time_us=0)
        self._reference: ReferenceHorizon | None = None
        self._attitude_sp: AttitudeThrustSetpoint | None = None
        self._thrust_frac = 0.0
        self._torque_sp: TorqueThrustSetpoint | None = None
        self._motors: Motors = _MOTORS_OFF
        self._last_fix: GnssFix | None = None
        self._battery: BatterySample | None = None
        self._pending_gps: GpsSample | None = None
        self._last_baro_us = self._last_mag_us = -SENSOR_TIMEOUT_US
        self._position_schedule = RateSchedule(POSITION_RATE_HZ)
        self._flying = False

    def restart(self, values: Mapping[str, float]) -> None:
        """The plant restarted (its time went back): the commander disarms and starts over (parameters,
        mission and fence kept), the estimator, its origin, the sensor timeouts and the 50 Hz schedule
        start again (EKF parameters as they are now), the controllers are built anew (their counts
        carried on); the vehicle is ready to fly once the estimator has aligned again. The operator
        hears of it through ``on_events``."""
        self.commander.restart()
        self._start_estimation(values)
        self._failing_since_us = None
        self._build_controllers(values, previous=self._controllers)
        self._frame = self._frame_end(0, self._health(self._state))
        self._record = None
        restarted = StatusText(Severity.WARNING, "Plant restarted: estimator and commander reset")
        self.on_events([*self.commander.pop_events(), restarted])

    # -- inputs -------------------------------------------------------------------------------------

    def set_link_state(self, *, gcs_link_ok: bool, offboard_signal_ok: bool) -> None:
        """Whether a ground station still counts as connected and offboard setpoints still arrive (the
        app's link health and offboard service, wall clock); read by the next frames' health."""
        self._gcs_link_ok = gcs_link_ok
        self._offboard_signal_ok = offboard_signal_ok

    def apply_parameters(self, values: Mapping[str, float], changed: str) -> None:
        """Take a parameter change into use (EKF settings apply at the next start)."""
        if changed in _CONTROL_PARAMS:
            self._build_controllers(values, previous=self._controllers)
        elif changed in _NAVIGATION_PARAMS:
            previous_active = self._active
            self.commander.update_config(
                config_from_values(NavigationConfig, values), config_from_values(LandDetectorConfig, values)
            )
            active = self._active
            if active is not previous_active:  # CTRL_TYPE: bumpless take-over from the last command
                self._take_over(active, position=True, vehicle=active.vehicle is not previous_active.vehicle)
                log.info("controller: %s", active.name)
        elif changed in _SAFETY_PARAMS:
            self.commander.set_safety_config(SafetyConfig.from_values(values))

    def on_battery(self, battery: BatterySample) -> None:
        """Keep the pack's newest numbers (the commander reads the charge at its next update)."""
        self._battery = battery

    def on_gps(self, fix: GnssFix) -> None:
        """Place a GPS fix in the local frame (once the origin is known) for the next IMU frame; a fix
        that fails to be placed is dropped and counted as a failure (module docstring)."""
        self._last_fix = fix
        try:
            gps = self._origin.on_fix(fix, float(self._state.pos_ned_m[2]))
            if gps is not None:
                self._pending_gps = gps
                self.commander.set_origin(self._origin.point)  # type: ignore[arg-type]  # known once gps is
        except Exception as exc:
            self._report_failure(fix.time_us, exc, "GPS fix dropped")

    def controller(self, name: str) -> FlightController:
        """The built controller ``name`` (KeyError if not registered), for benchmarks and tests that drive
        one directly; its counts reach :attr:`record` at the next frame."""
        return self._controllers[name]

    # -- outputs ------------------------------------------------------------------------------------

    @property
    def record(self) -> FlightRecord:
        """The newest frame's outputs (before the first frame: the initial state)."""
        record = self._record
        if record is None:
            record = self._record = self._publish()
        return record

    def take_solves(self) -> tuple[list[SolveReport], int]:
        """The online solvers' steps since the last call (at most the last
        :data:`autopilot.solve_log.QUEUE_STEPS`), and the index of the first in the count since start."""
        return self._solve_log.take()

    def estimator_report(self) -> EstimatorReport:
        """The estimator's health and position variances now (for ESTIMATOR_STATUS, 1 Hz)."""
        ekf = self._ekf
        var = ekf.covariance_diag
        return EstimatorReport(self._state.time_us, ekf.health, (float(var[0]), float(var[1]), float(var[2])))

    # -- configuration ------------------------------------------------------------------------------

    def _build_controllers(
        self, values: Mapping[str, float], previous: Mapping[str, FlightController] | None = None
    ) -> None:
        """Build the inner loop and every registered controller; the flying one takes over bumplessly,
        and each continues the counts of its ``previous`` instance (totals since start)."""
        self._inner = build_inner_loop(values, self._airframe)
        idle = self._inner.allocator.config.cmd_min
        self._idle_motors: Motors = (idle, idle, idle, idle)
        self._controllers = build_controllers(values, self._airframe, self._inner.cascade)
        self._by_type = tuple(self._controllers.values())  # CTRL_TYPE order: index = value
        if previous is not None:
            for name, controller in self._controllers.items():
                controller.carry_counts(previous[name])
        self._take_over(self._active, position=True, vehicle=True)
        self._refresh_diagnostics()

    @property
    def _active(self) -> FlightController:
        """The registered controller ``CTRL_TYPE`` selects."""
        return self._by_type[self.commander.config.controller_type]

    def _refresh_diagnostics(self) -> None:
        """Collect every controller's diagnostics (after they were built or carried their counts on)."""
        self._diagnostics = tuple(c.diagnostics() for c in self._by_type)
        self._solve_log.note(self._state.time_us, self._diagnostics)

    def _refresh_active_diagnostics(self) -> None:
        """After a step of the flying controller: only its diagnostics can have moved (the others did
        not run), so only its own are collected again; a solver's step goes to the solve log."""
        i = self.commander.config.controller_type
        d = self._diagnostics
        self._diagnostics = (*d[:i], self._by_type[i].diagnostics(), *d[i + 1:])
        self._solve_log.note(self._state.time_us, self._diagnostics)

    def _take_over(self, controller: FlightController, position: bool, vehicle: bool) -> None:
        """Reset ``controller``'s levels to continue from the commands flown (from scratch if not flying)."""
        flying = self._flying
        if position:
            controller.position.reset(self._state, self._attitude_sp if flying else None)
        if vehicle:
            controller.vehicle.reset(self._state, self._torque_sp if flying else None)

    # -- the frame ----------------------------------------------------------------------------------

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[Motors, bool]:
        """One 250 Hz frame; the motor commands and whether armed. Never raises: a frame that fails is
        answered with the failsafe's motors (module docstring)."""
        try:
            motors = self._run_frame(imu, baro, mag)
        except Exception as exc:
            motors = self._failed_frame(imu.time_us, exc)
        return motors, self.commander.armed

    def _run_frame(self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None) -> Motors:
        ekf = self._ekf
        ekf.predict(imu)
        gps, self._pending_gps = self._pending_gps, None
        if baro is not None:
            self._last_baro_us = baro.time_us
        if mag is not None:
            self._last_mag_us = mag.time_us
        if gps is not None or baro is not None or mag is not None:
            ekf.fuse(gps, baro, mag)
        self._state = state = ekf.state()
        health = self._health(state)
        t_us = imu.time_us
        if self._position_schedule.due(t_us):
            self._position_step(t_us, state, health)
        commander = self.commander
        if not commander.armed:
            self._motors = _MOTORS_OFF
        elif not self._flying or self._attitude_sp is None:
            self._motors = self._idle_motors
        else:
            vehicle = self._active.vehicle
            out = self._inner.update(state, self._attitude_sp, commander.touchdown, vehicle)
            self._torque_sp = out.torque_sp
            self._motors = out.motors
            if vehicle is not self._inner.cascade:  # a vehicle-level controller of its own: its counts
                self._refresh_active_diagnostics()
        self._frame = self._frame_end(t_us, health)
        self._record = None  # this frame's record is made when first read
        self._failing_since_us = None
        return self._motors

    def _failed_frame(self, t_us: int, exc: Exception) -> Motors:
        """The answer to a frame that raised (module docstring), reported."""
        commander = self.commander
        if self._failing_since_us is None:
            self._failing_since_us = t_us
        if not commander.armed:
            self._motors, what = _MOTORS_OFF, "off"
        elif not self._flying:
            self._motors, what = self._idle_motors, "at idle"
        elif t_us - self._failing_since_us < FAILING_FRAMES_TERMINATE_US:
            what = "held"  # self._motors: the last frame's
        else:
            commander.terminate()
            self._motors, self._flying, what = _MOTORS_OFF, False, "off (flight termination)"
            failing_ms = (t_us - self._failing_since_us) // 1000
            text = f"Failsafe: frames failing for {failing_ms} ms, flight termination"
            self.on_events([*commander.pop_events(), StatusText(Severity.CRITICAL, text)])
        self._record = None
        self._report_failure(t_us, exc, f"frame failed, motors {what}")
        return self._motors

    def _report_failure(self, t_us: int, exc: Exception, what: str) -> None:
        """Count a failure, log it (with the traceback at the 1st, 2nd, 4th … one) and tell the operator."""
        self._frame_errors += 1
        n = self._frame_errors
        if n & (n - 1) == 0:
            log.error("t=%d us: %s (%d failures so far)", t_us, what, n, exc_info=exc)
        self.on_events([FrameFailed(f"{what}: {_where(exc)}")])

    def _health(self, state: EstimatedState) -> VehicleHealth:
        """What the pre-arm checks and failsafes read now."""
        t = state.time_us
        fix = self._last_fix
        gps_ok = fix is not None and fix.fix_type >= 3 and t - fix.time_us < SENSOR_TIMEOUT_US
        sensors_ok = t - self._last_baro_us < SENSOR_TIMEOUT_US and t - self._last_mag_us < SENSOR_TIMEOUT_US
        battery = self._battery.remaining_frac if self._battery is not None else None
        return VehicleHealth(  # valid = EKF healthy
            state.valid, gps_ok, sensors_ok, self._gcs_link_ok, self._offboard_signal_ok, battery
        )

    def _position_step(self, t_us: int, state: EstimatedState, health: VehicleHealth) -> None:
        commander = self.commander
        commander.update(t_us, state, health, self._thrust_frac if self._flying else 0.0)
        events = commander.pop_events()
        if events:
            self.on_events(events)
        flying = commander.motors_engaged
        controller = self._active
        if flying and not self._flying:
            controller.position.reset(state, None)
            self._inner.reset(state, controller.vehicle)
        self._flying = flying
        shape = controller.reference
        self._reference = ref = commander.reference(t_us, shape.dt_s, shape.n)
        if flying:
            setpoint = controller.position.update(state, ref)
            # the reference goes on to the vehicle level (the altitude reference of mpc-att's MPC)
            changes: dict[str, object] = {"reference": ref}
            if commander.touchdown:  # as PX4 with ground contact: level, no horizontal thrust; turn slowly;
                # the ground holds the height: the vehicle level follows the thrust setpoint
                yaw_rad = euler_from_quat(setpoint.quat_wxyz)[2]
                changes["quat_wxyz"] = quat_from_euler(0.0, 0.0, yaw_rad)
                changes["rate_max_frd_rps"] = _TOUCHDOWN_RATES_RPS
                changes["reference"] = None
            setpoint = dataclasses.replace(setpoint, **changes)
            self._attitude_sp = setpoint
            self._thrust_frac = setpoint.thrust_n / self._airframe.max_thrust_n
            self._refresh_active_diagnostics()
        else:
            self._attitude_sp = None
            self._thrust_frac = 0.0
            self._torque_sp = None

    def _frame_end(self, t_us: int, health: VehicleHealth) -> _FrameEnd:
        return _FrameEnd(
            t_us, health, self._last_fix, self.commander.armed, self._active.name, self._diagnostics
        )

    def _publish(self) -> FlightRecord:
        """The record of the last frame: :attr:`_frame`, and the estimator, setpoints and motors, which
        change only in frames."""
        frame = self._frame
        torque = self._torque_sp
        rates = None if torque is None else torque.rates_frd_rps
        return FlightRecord(
            time_us=frame.time_us,
            armed=frame.armed,
            estimate=EstimateRecord(self._state, self._ekf.validity()),
            health=frame.health,
            gps=frame.gps,
            reference=self._reference,
            attitude_sp=self._attitude_sp,
            thrust_frac=self._thrust_frac,
            rate_sp=None if rates is None else RateThrustSetpoint(torque.time_us, rates, torque.thrust_n),
            torque_sp=torque,
            motors=self._motors,
            controller=frame.controller,
            diagnostics=frame.diagnostics,
            battery=self._battery,
            frame_errors=self._frame_errors,
        )


def _where(exc: Exception) -> str:
    """``TypeName in file.py:function`` of the innermost frame that raised (the same for every repeat of
    one fault, so repeats are recognised and held back)."""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is None:
        return type(exc).__name__
    code = tb.tb_frame.f_code
    return f"{type(exc).__name__} in {Path(code.co_filename).name}:{code.co_name}"
