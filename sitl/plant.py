"""The plant without sockets: physics, wind and sensors on simulated time, producing HIL frames.

One frame per IMU period. :meth:`Plant.frame` gives the encoded packets of the frame at
:attr:`Plant.time_us` (HIL_GPS when a fix is delivered, HIL_STATE_QUATERNION at the truth rate,
BATTERY_STATUS at its rate when a pack is modelled, then HIL_SENSOR; the bridge sends them as one
datagram); :meth:`Plant.advance` applies the motor commands answering it for one IMU period of fixed
physics steps, after the motor failures (:mod:`sitl.motor_failures`) and, with sag, the pack's
voltage (:mod:`sitl.battery`) have limited them, and then draws the frame's charge from the pack; a
payload change (:mod:`sitl.payload`) due by the frame's time swaps in the model of the new mass first.
Every random stream comes from ``--seed`` through ``SeedSequence.spawn``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, Vec3, ned_to_geodetic
from flightkit.hil import HIL_SENSOR_ACCEL, HIL_SENSOR_BARO, HIL_SENSOR_GYRO, HIL_SENSOR_MAG
from flightkit.home import GeodeticPoint
from flightkit.simclock import USEC_PER_S, RateSchedule
from sitl.battery import Battery, BatteryConfig, shaft_power_w
from sitl.dynamics import MotorCommands, PlantState, QuadrotorModel
from sitl.ground import HARD_LANDING_SPEED_MPS
from sitl.hil_messages import HilEncoder
from sitl.motor_failures import MotorFailure, MotorHealth
from sitl.payload import PayloadChange, masses_after
from sitl.rotation import ned_to_body
from sitl.sensors.baro import BaroConfig, Barometer, isa_density_ratio
from sitl.sensors.gps import Gps, GpsConfig
from sitl.sensors.imu import Imu, ImuConfig
from sitl.sensors.mag import MagConfig, Magnetometer
from sitl.wind import Wind, WindConfig

log = logging.getLogger("sitl.plant")


DEFAULT_HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
"""Where the vehicle stands at the start, on the ground (the NED origin of the plant's truth)."""


@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant is built from. ``airframe`` is the true (possibly scaled) one."""

    airframe: Airframe
    home: GeodeticPoint = DEFAULT_HOME
    wind: WindConfig = field(default_factory=WindConfig)
    seed: int = 0
    physics_rate_hz: float = 1000.0
    truth_rate_hz: float = 50.0
    imu: ImuConfig = field(default_factory=ImuConfig)
    baro: BaroConfig = field(default_factory=BaroConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    battery: BatteryConfig | None = None
    """The flight pack; None: no battery modelled (no BATTERY_STATUS, no sag)."""
    motor_failures: tuple[MotorFailure, ...] = ()
    """Failures scheduled from the start (``--motor-failure``)."""
    cg_offset_frd_m: Vec3 = (0.0, 0.0, 0.0)
    """The centre of gravity's offset from the rotors' geometric centre (body FRD, m; ``--cg-offset``)."""
    payload_changes: tuple[PayloadChange, ...] = ()
    """Mass changes in flight (``--payload-change``)."""

    def __post_init__(self) -> None:
        arm_m = self.airframe.arm_length_m
        if not all(abs(c) < arm_m for c in self.cg_offset_frd_m[:2]):
            raise ValueError(f"centre-of-gravity offset {self.cg_offset_frd_m} m: its x and y must be "
                             f"within the arm length, |x|, |y| < {arm_m:g} m")
        masses_after(self.airframe.mass_kg, self.payload_changes)  # ValueError if the mass would reach 0

    def noiseless(self) -> PlantConfig:
        """The same plant with every sensor noise and bias and the wind gusts off (mean wind kept)."""
        return dataclasses.replace(
            self,
            wind=dataclasses.replace(self.wind, gust_std_horizontal_mps=0.0, gust_std_vertical_mps=0.0),
            imu=self.imu.noiseless(),
            baro=self.baro.noiseless(),
            mag=self.mag.noiseless(),
            gps=self.gps.noiseless(),
        )


def frame_timing(physics_rate_hz: float, imu_rate_hz: float) -> tuple[int, int]:
    """(physics step µs, physics steps per IMU frame); ValueError unless they divide evenly."""
    if physics_rate_hz <= 0 or imu_rate_hz <= 0:
        raise ValueError("physics and IMU rates must be > 0 Hz")
    step_us = USEC_PER_S / physics_rate_hz
    steps = physics_rate_hz / imu_rate_hz
    if step_us != round(step_us) or steps != round(steps) or steps < 1:
        raise ValueError(
            f"physics rate {physics_rate_hz:g} Hz must be a whole number of µs per step and a whole "
            f"multiple of the IMU rate {imu_rate_hz:g} Hz"
        )
    return round(step_us), round(steps)


class Plant:
    """The simulated vehicle and its sensors, advanced one IMU frame at a time."""

    def __init__(self, config: PlantConfig, initial_state: PlantState | None = None) -> None:
        self.config = config
        airframe, cg_offset = config.airframe, config.cg_offset_frd_m
        self.model = QuadrotorModel(airframe, cg_offset_frd_m=cg_offset)
        self._payload_due = [  # (time s, the model of the mass from then on)
            (at_s, QuadrotorModel(dataclasses.replace(airframe, mass_kg=mass_kg), cg_offset_frd_m=cg_offset))
            for at_s, mass_kg in masses_after(airframe.mass_kg, config.payload_changes)
        ]
        self.state = initial_state if initial_state is not None else PlantState()
        self.time_us = 0
        step_us, self._steps_per_frame = frame_timing(config.physics_rate_hz, config.imu.rate_hz)
        self._dt_s = step_us / USEC_PER_S
        self.frame_period_us = step_us * self._steps_per_frame
        self._winds = np.zeros((self._steps_per_frame, 3))  # each physics step's wind in the frame (NED m/s)
        self._touchdown_speeds = np.zeros(self._steps_per_frame)  # filled by QuadrotorModel.steps
        imu_seed, baro_seed, mag_seed, gps_seed, wind_seed = np.random.SeedSequence(config.seed).spawn(5)
        home = config.home
        self.imu = Imu(config.imu, np.random.default_rng(imu_seed))
        self.baro = Barometer(config.baro, np.random.default_rng(baro_seed))
        self.mag = Magnetometer(config.mag, np.random.default_rng(mag_seed))
        self.gps = Gps(config.gps, np.random.default_rng(gps_seed), home.lat_deg, home.lon_deg, home.alt_m)
        self.wind = Wind(config.wind, np.random.default_rng(wind_seed), self._dt_s)
        self._baro_due = RateSchedule(config.baro.rate_hz)
        self._mag_due = RateSchedule(config.mag.rate_hz)
        self._gps_due = RateSchedule(config.gps.rate_hz)
        self._truth_due = RateSchedule(config.truth_rate_hz)
        self._mag_frd_gauss = (0.0, 0.0, 0.0)
        self._baro = (0.0, 0.0, 0.0)
        self.encoder = HilEncoder()
        self.touchdowns = 0
        self.hard_landings = 0
        self._frame_mean: tuple[Vec3, Vec3] | None = None  # what the IMU integrated over the last frame
        self.battery = Battery(config.battery.pack) if config.battery is not None else None
        self._battery_due = RateSchedule(config.battery.rate_hz if config.battery is not None else 0.0)
        self._sag = config.battery is not None and config.battery.sag
        self.motor_health = MotorHealth()
        for failure in config.motor_failures:
            self.motor_health.schedule(failure)

    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return self.time_us / USEC_PER_S

    def frame(self) -> list[bytes]:
        """The encoded packets of the frame at :attr:`time_us`, in sending order; call once per frame."""
        t, s = self.time_us, self.state
        home = self.config.home
        packets = []
        if self._gps_due.due(t):
            self.gps.measure(t, s.pos_ned_m, s.vel_ned_mps)
        fix = self.gps.pop_ready(t)
        if fix is not None:
            packets.append(self.encoder.gps(t, fix))
        if self._truth_due.due(t):
            wind = self.wind.wind_ned_mps
            lat_lon_alt = ned_to_geodetic(s.pos_ned_m, home.lat_deg, home.lon_deg, home.alt_m)
            airspeed = math.dist(s.vel_ned_mps, wind)
            indicated = airspeed * math.sqrt(isa_density_ratio(lat_lon_alt[2]))
            specific_force = self.model.specific_force_frd(s, wind)
            packets.append(
                self.encoder.state_quaternion(t, s, lat_lon_alt, specific_force, airspeed, indicated)
            )
        if self._frame_mean is None:  # the first frame: nothing integrated yet, the IMU reads the model
            imu = self.imu.sample(self.model.specific_force_frd(s, self.wind.wind_ned_mps), s.rates_frd_rps)
        else:
            accel_ned, rates_frd = self._frame_mean
            imu = self.imu.sample(
                ned_to_body(s.quat_wxyz, (accel_ned[0], accel_ned[1], accel_ned[2] - GRAVITY_MPS2)), rates_frd
            )
        updated = HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO
        if self._mag_due.due(t):
            self._mag_frd_gauss = self.mag.sample(s.quat_wxyz)
            updated |= HIL_SENSOR_MAG
        if self._baro_due.due(t):
            self._baro = self.baro.sample(home.alt_m - s.pos_ned_m[2])
            updated |= HIL_SENSOR_BARO
        if self.battery is not None and self._battery_due.due(t):
            packets.append(self.encoder.battery(self.battery.reading()))
        packets.append(self.encoder.sensor(t, imu, self._mag_frd_gauss, self._baro, updated))
        return packets

    def fail_motor(self, failure: MotorFailure) -> None:
        """Schedule a motor failure (one injected now has ``at_s`` = :attr:`time_s`)."""
        self.motor_health.schedule(failure)

    def advance(self, commands: MotorCommands) -> None:
        """Hold the normalised motor commands (each in [0, 1]) for one frame period."""
        for failure in self.motor_health.update(self.time_s):
            log.warning("motor %d at %.0f %% of its thrust from t=%.3f s", failure.motor,
                        100.0 * failure.thrust_frac, self.time_s)
        while self._payload_due and self._payload_due[0][0] <= self.time_s:
            self.model = self._payload_due.pop(0)[1]
            log.warning("payload change: mass %.3f kg from t=%.3f s", self.model.airframe.mass_kg,
                        self.time_s)
        commands = self._limited(commands)
        winds, wind = self._winds, self.wind
        for i in range(self._steps_per_frame):
            winds[i] = wind.advance()
        start = self.state
        state, touchdowns = self.model.steps(start, commands, self._dt_s, winds, self._touchdown_speeds)
        self.state = state
        for i in range(touchdowns):
            self._touched_down(float(self._touchdown_speeds[i]))
        self.time_us += self.frame_period_us
        period_s = self.frame_period_us / USEC_PER_S
        self._frame_mean = frame_mean_motion(start, state, period_s)
        if self.battery is not None:
            power_w = shaft_power_w(state.rotor_speeds_radps, self.config.airframe.drag_torque_coeff_nm_s2)
            self.battery.advance(power_w, period_s)

    def _limited(self, commands: MotorCommands) -> MotorCommands:
        """The commands the motors can follow: failed motors scaled down, with sag each capped at the
        speed the pack can drive; unchanged (the same object) when neither applies."""
        factors = self.motor_health.speed_factors
        if self._sag:
            assert self.battery is not None
            cap = self.battery.speed_limit_frac()
            commands = (min(commands[0], cap), min(commands[1], cap), min(commands[2], cap),
                        min(commands[3], cap))
        if factors is not None:
            c1, c2, c3, c4 = (min(1.0, max(0.0, c)) for c in commands)
            commands = (c1 * factors[0], c2 * factors[1], c3 * factors[2], c4 * factors[3])
        return commands

    def _touched_down(self, speed_mps: float) -> None:
        self.touchdowns += 1
        if speed_mps > HARD_LANDING_SPEED_MPS:
            self.hard_landings += 1
            log.warning("hard landing at t=%.3f s: %.2f m/s (limit %.1f m/s)", self.time_s, speed_mps,
                        HARD_LANDING_SPEED_MPS)
        else:
            log.info("touchdown at t=%.3f s: %.2f m/s", self.time_s, speed_mps)


def frame_mean_motion(start: PlantState, end: PlantState, period_s: float) -> tuple[Vec3, Vec3]:
    """Mean kinematic acceleration (NED, m/s²) and mean body rate (FRD, rad/s) between two states.

    An integrating IMU reports these (delta velocity and delta angle over its sample period), so a
    touchdown, which stops and levels the vehicle within one physics step, is felt as it happens.
    """
    v0, v1 = start.vel_ned_mps, end.vel_ned_mps
    accel = ((v1[0] - v0[0]) / period_s, (v1[1] - v0[1]) / period_s, (v1[2] - v0[2]) / period_s)
    aw, ax, ay, az = start.quat_wxyz
    bw, bx, by, bz = end.quat_wxyz
    # q_rel = conj(q_start) ⊗ q_end: the rotation over the frame, in the starting body frame
    rw = aw * bw + ax * bx + ay * by + az * bz
    rx = aw * bx - ax * bw - ay * bz + az * by
    ry = aw * by + ax * bz - ay * bw - az * bx
    rz = aw * bz - ax * by + ay * bx - az * bw
    if rw < 0.0:
        rw, rx, ry, rz = -rw, -rx, -ry, -rz
    sin_half = math.sqrt(rx * rx + ry * ry + rz * rz)
    scale = 2.0 * math.atan2(sin_half, rw) / (sin_half * period_s) if sin_half > 1e-12 else 2.0 / period_s
    return accel, (rx * scale, ry * scale, rz * scale)
