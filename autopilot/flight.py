"""The flight core: estimator, commander and control loops run frame by frame on simulated time.

No sockets: :class:`autopilot.hil.HilLink` hands it every IMU frame and sends its motor commands
back; the app reads its attributes for telemetry. Per 250 Hz IMU frame:

1. EKF prediction, then the GPS / baro / magnetometer updates that arrived with the frame;
2. at 50 Hz: commander (modes, mission, land detector, failsafes), reference horizon, and the
   position controller chosen by ``CTRL_TYPE`` (PID or MPC; both give an attitude + thrust setpoint);
3. attitude P → rate PID → control allocation (the inverse of eq 10) → four motor commands.

Disarmed: motors 0. Armed on the ground (before a launch, after a touchdown): motors at idle and
the controllers held in reset, so nothing winds up before liftoff.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping

from autopilot.control.allocation import AllocationConfig, ControlAllocator
from autopilot.control.attitude import AttitudeConfig, AttitudeController
from autopilot.control.interface import PositionController
from autopilot.control.mpc_position import MpcConfig, MpcPositionController
from autopilot.control.pid_position import PidPositionConfig, PidPositionController
from autopilot.control.rate import RateConfig, RateController
from autopilot.control.thrust_vector import ThrustVectorConfig
from autopilot.estimation.config import EkfConfig
from autopilot.estimation.ekf import NavigationEkf
from autopilot.navigation.arming import VehicleHealth
from autopilot.navigation.commander import Commander
from autopilot.navigation.config import (
    SAFETY_CONFIG_CLASSES,
    ControllerType,
    LandDetectorConfig,
    NavigationConfig,
    SafetyConfig,
)
from autopilot.navigation.events import Event
from autopilot.paramspec import config_from_values, specs_of
from autopilot.topics import (
    AttitudeThrustSetpoint,
    BaroSample,
    BatterySample,
    EstimatedState,
    GpsSample,
    ImuSample,
    MagSample,
    RateThrustSetpoint,
    ReferenceHorizon,
)
from flightkit.airframe import Airframe
from flightkit.frames import euler_from_quat, quat_from_euler
from flightkit.simclock import RateSchedule

log = logging.getLogger("autopilot.flight")

POSITION_RATE_HZ = 50.0
SENSOR_TIMEOUT_US = 1_000_000  # a sensor silent this long (sim time) counts as missing
CONTROL_CONFIGS = (
    PidPositionConfig, MpcConfig, ThrustVectorConfig, AttitudeConfig, RateConfig, AllocationConfig
)
"""Config classes the control loops are built from (rebuilt when one of their parameters changes)."""
_CONTROL_PARAMS = {spec.name for cls in CONTROL_CONFIGS for spec in specs_of(cls)}
_NAVIGATION_PARAMS = {spec.name for cls in (NavigationConfig, LandDetectorConfig) for spec in specs_of(cls)}
_SAFETY_PARAMS = {spec.name for cls in SAFETY_CONFIG_CLASSES for spec in specs_of(cls)}

Motors = tuple[float, float, float, float]
_MOTORS_OFF: Motors = (0.0, 0.0, 0.0, 0.0)


class FlightCore:
    """Estimation, navigation and control of one vehicle (the app's ``hil.FrameHandler`` runs its frames)."""

    def __init__(self, values: Mapping[str, float], airframe: Airframe) -> None:
        self.airframe = airframe
        self.ekf = NavigationEkf(config_from_values(EkfConfig, values))
        self.commander = Commander(
            config_from_values(NavigationConfig, values), config_from_values(LandDetectorConfig, values)
        )
        self.gcs_link_ok: Callable[[], bool] = lambda: True
        """Whether a ground station still counts as connected (the app's link health; read at 50 Hz)."""
        self.offboard_signal_ok: Callable[[], bool] = lambda: False
        """Whether offboard setpoints still arrive (the app's offboard service; read at 50 Hz)."""
        self.commander.set_safety_config(SafetyConfig.from_values(values))
        self.on_events: Callable[[list[Event]], None] = lambda events: None
        self.state = EstimatedState(time_us=0)
        self.reference: ReferenceHorizon | None = None
        self.attitude_sp: AttitudeThrustSetpoint | None = None
        self.rate_sp: RateThrustSetpoint | None = None
        self.motors: Motors = _MOTORS_OFF
        self.last_gps: GpsSample | None = None
        self.battery: BatterySample | None = None
        self._pending_gps: GpsSample | None = None
        self._last_baro_us = self._last_mag_us = -SENSOR_TIMEOUT_US
        self._position_schedule = RateSchedule(POSITION_RATE_HZ)
        self._flying = False
        self._build_controllers(values)

    # -- configuration ------------------------------------------------------------------------------

    def _build_controllers(self, values: Mapping[str, float]) -> None:
        pid_cfg, mpc_cfg, thrust_cfg, att_cfg, rate_cfg, alloc_cfg = (
            config_from_values(cls, values) for cls in CONTROL_CONFIGS
        )
        self.pid = PidPositionController(pid_cfg, thrust_cfg, self.airframe)
        self.mpc = MpcPositionController(mpc_cfg, pid_cfg, thrust_cfg, self.airframe)
        self.attitude = AttitudeController(att_cfg)
        self.rate = RateController(rate_cfg, self.airframe)
        self.allocator = ControlAllocator(alloc_cfg, self.airframe)
        self._idle_motors: Motors = (alloc_cfg.cmd_min,) * 4  # type: ignore[assignment]
        self.controller.reset(self.state, self.attitude_sp if self._flying else None)

    def apply_parameters(self, values: Mapping[str, float], changed: str) -> None:
        """Take a parameter change into use (EKF settings apply at the next start)."""
        if changed in _CONTROL_PARAMS:
            previous = self.mpc
            self._build_controllers(values)
            self.mpc.solve_failures += previous.solve_failures  # the counts are totals since start
            self.mpc.fallbacks += previous.fallbacks
        elif changed in _NAVIGATION_PARAMS:
            previous = self.controller
            self.commander.update_config(
                config_from_values(NavigationConfig, values), config_from_values(LandDetectorConfig, values)
            )
            if self.controller is not previous:  # CTRL_TYPE: bumpless take-over from the last command
                self.controller.reset(self.state, self.attitude_sp if self._flying else None)
                log.info("position controller: %s", self.controller_name)
        elif changed in _SAFETY_PARAMS:
            self.commander.set_safety_config(SafetyConfig.from_values(values))

    @property
    def controller(self) -> PositionController:
        """The position controller ``CTRL_TYPE`` selects."""
        return self.mpc if self.commander.config.controller_type == ControllerType.MPC else self.pid

    @property
    def controller_name(self) -> str:
        """``mpc`` or ``pid``."""
        return "mpc" if self.controller is self.mpc else "pid"

    # -- health -------------------------------------------------------------------------------------

    def health(self) -> VehicleHealth:
        """What the pre-arm checks and failsafes read now."""
        t = self.state.time_us
        gps = self.last_gps
        gps_ok = gps is not None and gps.fix_type >= 3 and t - gps.time_us < SENSOR_TIMEOUT_US
        sensors_ok = t - self._last_baro_us < SENSOR_TIMEOUT_US and t - self._last_mag_us < SENSOR_TIMEOUT_US
        battery = self.battery.remaining_frac if self.battery is not None else None
        return VehicleHealth(  # valid = EKF healthy
            self.state.valid, gps_ok, sensors_ok, self.gcs_link_ok(), self.offboard_signal_ok(), battery
        )

    # -- the frame ----------------------------------------------------------------------------------

    def on_battery(self, battery: BatterySample) -> None:
        """Keep the pack's newest numbers (the commander reads the charge at its next update)."""
        self.battery = battery

    def on_gps(self, gps: GpsSample) -> None:
        """Keep a GPS fix for the next IMU frame."""
        self._pending_gps = gps
        self.last_gps = gps

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[Motors, bool]:
        """One 250 Hz frame; the motor commands and whether armed."""
        ekf = self.ekf
        ekf.predict(imu)
        gps, self._pending_gps = self._pending_gps, None
        if baro is not None:
            self._last_baro_us = baro.time_us
        if mag is not None:
            self._last_mag_us = mag.time_us
        if gps is not None or baro is not None or mag is not None:
            ekf.fuse(gps, baro, mag)
        self.state = state = ekf.state()
        t_us = imu.time_us
        if self._position_schedule.due(t_us):
            self._position_step(t_us, state)
        commander = self.commander
        if not commander.armed:
            self.motors = _MOTORS_OFF
        elif not self._flying or self.attitude_sp is None:
            self.motors = self._idle_motors
        else:
            self.rate_sp = self.attitude.update(state, self.attitude_sp)
            torque_sp = self.rate.update(state, self.rate_sp, integrate=not commander.ground_contact)
            allocation = self.allocator.allocate(torque_sp)
            self.rate.set_saturation(allocation.saturation_positive, allocation.saturation_negative)
            c = allocation.commands
            self.motors = (float(c[0]), float(c[1]), float(c[2]), float(c[3]))
        return self.motors, commander.armed

    def _position_step(self, t_us: int, state: EstimatedState) -> None:
        commander = self.commander
        thrust_fraction = (
            self.attitude_sp.thrust_n / self.airframe.max_thrust_n
            if self._flying and self.attitude_sp is not None else 0.0
        )
        commander.update(t_us, state, self.health(), thrust_fraction)
        events = commander.pop_events()
        if events:
            self.on_events(events)
        flying = commander.motors_engaged
        if flying and not self._flying:
            self.controller.reset(state, None)
            self.rate.reset()
        self._flying = flying
        mpc = self.mpc
        self.reference = ref = commander.reference(t_us, mpc.dt_s, mpc.n)
        if flying:
            setpoint = self.controller.update(state, ref)
            if commander.ground_contact:  # as PX4: on the ground, no horizontal thrust
                yaw_rad = euler_from_quat(setpoint.quat_wxyz)[2]
                setpoint = dataclasses.replace(setpoint, quat_wxyz=quat_from_euler(0.0, 0.0, yaw_rad))
            self.attitude_sp = setpoint
        else:
            self.attitude_sp = None
            self.rate_sp = None

