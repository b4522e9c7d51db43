"""A small seeded truth trajectory and sensor generator for the estimator tests (the autopilot cannot
import the plant; PX4's EKF tests keep their own simulated sensors the same way).

Truth: smooth (minimum-jerk) position segments, attitude that a quadrotor needs for that acceleration
and a given yaw, or a fixed attitude at rest. Sensors share the IMU's tick grid (250 Hz): an IMU
sample at t_k reports the mean rate over [t_{k-1}, t_k] and the mid-interval specific force; baro and
mag every 5th tick, GPS every 25th, with the plant's noise models (``PlantNoise``, whose defaults are
sitl's sensor config defaults).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from autopilot.estimation import NavigationEkf
from autopilot.topics import BaroSample, GpsSample, ImuSample, MagSample
from flightkit.frames import GRAVITY_MPS2, quat_from_euler, quat_to_rotmat
from sitl.sensors.baro import BaroConfig
from sitl.sensors.gps import GpsConfig
from sitl.sensors.imu import ImuConfig
from sitl.sensors.mag import MagConfig

HOME_ALT_M = 488.0
IMU_PERIOD_US = 4000
BARO_MAG_EVERY = 5  # 50 Hz
GPS_EVERY = 25  # 10 Hz


_IMU, _BARO, _MAG, _GPS = ImuConfig(), BaroConfig(), MagConfig(), GpsConfig()


@dataclass(frozen=True)
class PlantNoise:
    """The plant's sensor models; every default but ``baro_bias_init_m`` is sitl's own default."""

    accel_noise_mps2: float = _IMU.accel_noise_std_mps2  # white, per 250 Hz sample
    accel_bias_rw: float = _IMU.accel_bias_random_walk_mps2_per_sqrt_s  # m/s²/√s
    accel_bias_init_mps2: float = _IMU.accel_bias_initial_std_mps2
    gyro_noise_rps: float = _IMU.gyro_noise_std_rps
    gyro_bias_rw: float = _IMU.gyro_bias_random_walk_rps_per_sqrt_s  # rad/s/√s
    gyro_bias_init_rps: float = _IMU.gyro_bias_initial_std_rps
    baro_noise_m: float = _BARO.alt_noise_std_m
    baro_bias_rw: float = _BARO.alt_bias_random_walk_m_per_sqrt_s  # m/√s
    baro_bias_init_m: float = 0.5  # the plant's starts at 0: here the filter must find an offset at start
    mag_noise_gauss: float = _MAG.noise_std_gauss
    field_strength_gauss: float = _MAG.field_strength_gauss
    declination_deg: float = _MAG.declination_deg
    inclination_deg: float = _MAG.inclination_deg
    gps_pos_noise_m: float = _GPS.horizontal_noise_std_m
    gps_alt_noise_m: float = _GPS.vertical_noise_std_m
    gps_vel_noise_mps: float = _GPS.velocity_noise_std_mps

    def field_ned_gauss(self) -> np.ndarray:
        """The earth field in NED (gauss), as the plant's magnetometer computes it."""
        mag = MagConfig(
            field_strength_gauss=self.field_strength_gauss,
            declination_deg=self.declination_deg,
            inclination_deg=self.inclination_deg,
        )
        return np.array(mag.field_ned_gauss())


# A trajectory maps times (n,) to position, velocity, acceleration (n, 3) NED and rotation (n, 3, 3).
Trajectory = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def at_rest(
    pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    roll_deg: float = 0.0,
    pitch_deg: float = 0.0,
    yaw_deg: float = 0.0,
) -> Trajectory:
    """A vehicle standing still at ``pos_ned_m`` with a fixed attitude."""
    rot = quat_to_rotmat(quat_from_euler(*np.radians([roll_deg, pitch_deg, yaw_deg])))

    def sample(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n = len(t)
        return np.tile(pos_ned_m, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)), np.tile(rot, (n, 1, 1))

    return sample


def _attitude_for(acc_ned: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) whose body −z is along the specific force for ``acc_ned`` at ``yaw_rad``."""
    force = acc_ned - np.array([0.0, 0.0, GRAVITY_MPS2])
    z_b = -force / np.linalg.norm(force, axis=1, keepdims=True)
    x_c = np.stack([np.cos(yaw_rad), np.sin(yaw_rad), np.zeros_like(yaw_rad)], axis=1)
    y_b = np.cross(z_b, x_c)
    y_b /= np.linalg.norm(y_b, axis=1, keepdims=True)
    x_b = np.cross(y_b, z_b)
    return np.stack([x_b, y_b, z_b], axis=2)


def waypoint_flight(
    waypoints_ned_m: list[tuple[float, float, float]],
    durations_s: list[float],
    start_s: float,
    yaw0_deg: float = 30.0,
    yaw_amp_deg: float = 20.0,
    yaw_period_s: float = 15.0,
) -> Trajectory:
    """Minimum-jerk legs between waypoints (rest before ``start_s`` and after the last), yaw swinging
    sinusoidally around ``yaw0_deg`` while flying."""
    points = np.asarray(waypoints_ned_m, dtype=float)
    starts = start_s + np.concatenate([[0.0], np.cumsum(durations_s)])
    end_s = starts[-1]

    def sample(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(durations_s) - 1)
        big_t = np.asarray(durations_s)[k]
        s = np.clip((t - starts[k]) / big_t, 0.0, 1.0)[:, None]
        delta = points[k + 1] - points[k]
        pos = points[k] + delta * (10 * s**3 - 15 * s**4 + 6 * s**5)
        vel = delta * (30 * s**2 - 60 * s**3 + 30 * s**4) / big_t[:, None]
        acc = delta * (60 * s - 180 * s**2 + 120 * s**3) / (big_t**2)[:, None]
        flying = np.clip(t, start_s, end_s) - start_s
        yaw = np.radians(yaw0_deg + yaw_amp_deg * np.sin(2 * np.pi * flying / yaw_period_s))
        return pos, vel, acc, _attitude_for(acc, yaw)

    return sample


def square_flight(rest_s: float = 3.0) -> Trajectory:
    """Rest, take off to 5 m, fly a 10 m square (about 2 m/s peak), ~45 s after the rest."""
    alt = -5.0
    points = [(0, 0, 0), (0, 0, alt), (10, 0, alt), (10, 10, alt), (0, 10, alt), (0, 0, alt)]
    return waypoint_flight(points, [5.0, 7.5, 7.5, 7.5, 7.5], rest_s)


@dataclass
class Truth:
    """True state at every IMU tick."""

    time_us: np.ndarray  # (n,)
    pos_ned_m: np.ndarray  # (n, 3)
    vel_ned_mps: np.ndarray
    rot: np.ndarray  # (n, 3, 3) body FRD → NED
    gyro_bias_rps: np.ndarray  # (n, 3)
    accel_bias_mps2: np.ndarray


@dataclass
class SensorLog:
    """Sensor samples keyed by IMU tick index (tests may drop or alter samples), and the truth."""

    imu: list[ImuSample]
    baro: dict[int, BaroSample]
    mag: dict[int, MagSample]
    gps: dict[int, GpsSample]
    truth: Truth


def simulate(
    trajectory: Trajectory,
    duration_s: float,
    seed: int,
    noise: PlantNoise = PlantNoise(),
    gyro_bias0_rps: tuple[float, float, float] | None = None,
    accel_bias0_mps2: tuple[float, float, float] | None = None,
) -> SensorLog:
    """Sample ``trajectory`` for ``duration_s`` and generate noisy sensors with ``seed``.

    The IMU biases start at the given values, or drawn with the plant's initial bias std.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * 1e6 / IMU_PERIOD_US)) + 1
    dt_s = IMU_PERIOD_US / 1e6
    t_s = np.arange(n) * dt_s
    pos, vel, _, rot = trajectory(t_s)
    _, _, acc_mid, rot_mid = trajectory(t_s - 0.5 * dt_s)
    _, _, _, rot_prev = trajectory(t_s - dt_s)

    rel = Rotation.from_matrix(np.einsum("nji,njk->nik", rot_prev, rot))
    gyro_true = rel.as_rotvec() / dt_s
    force = acc_mid - np.array([0.0, 0.0, GRAVITY_MPS2])
    accel_true = np.einsum("nji,nj->ni", rot_mid, force)

    def random_walk(init_std: float, rw: float, size: tuple[int, ...], init: object = None) -> np.ndarray:
        steps = rng.normal(0.0, rw * math.sqrt(dt_s), size)
        steps[0] = rng.normal(0.0, init_std, size[1:]) if init is None else init
        return np.cumsum(steps, axis=0)

    gyro_bias = random_walk(noise.gyro_bias_init_rps, noise.gyro_bias_rw, (n, 3), gyro_bias0_rps)
    accel_bias = random_walk(noise.accel_bias_init_mps2, noise.accel_bias_rw, (n, 3), accel_bias0_mps2)
    baro_bias = random_walk(noise.baro_bias_init_m, noise.baro_bias_rw, (n,))
    gyro = gyro_true + gyro_bias + rng.normal(0.0, noise.gyro_noise_rps, (n, 3))
    accel = accel_true + accel_bias + rng.normal(0.0, noise.accel_noise_mps2, (n, 3))
    field_body = np.einsum("nji,j->ni", rot, noise.field_ned_gauss())
    mag = field_body + rng.normal(0.0, noise.mag_noise_gauss, (n, 3))
    baro = HOME_ALT_M - pos[:, 2] + baro_bias + rng.normal(0.0, noise.baro_noise_m, n)
    gps_std = np.array([noise.gps_pos_noise_m] * 2 + [noise.gps_alt_noise_m])
    gps_pos = pos + rng.normal(0.0, 1.0, (n, 3)) * gps_std
    gps_vel = vel + rng.normal(0.0, noise.gps_vel_noise_mps, (n, 3))

    time_us = np.arange(n, dtype=np.int64) * IMU_PERIOD_US
    us = [int(v) for v in time_us]
    return SensorLog(
        imu=[ImuSample(us[k], accel[k], gyro[k]) for k in range(n)],
        baro={k: BaroSample(us[k], float(baro[k])) for k in range(0, n, BARO_MAG_EVERY)},
        mag={k: MagSample(us[k], mag[k]) for k in range(0, n, BARO_MAG_EVERY)},
        gps={k: GpsSample(us[k], gps_pos[k], gps_vel[k], 0.5, 0.8, 3, 12) for k in range(0, n, GPS_EVERY)},
        truth=Truth(time_us, pos, vel, rot, gyro_bias, accel_bias),
    )


@dataclass
class Estimates:
    """The filter's outputs at the recorded ticks."""

    tick: np.ndarray  # (m,) indices into the truth
    pos_ned_m: np.ndarray  # (m, 3)
    vel_ned_mps: np.ndarray
    quat_wxyz: np.ndarray  # (m, 4)
    covariance: np.ndarray  # (m, 16, 16)


def feed(ekf: NavigationEkf, log: SensorLog, tick: int) -> None:
    """Hand one tick's samples to the filter, IMU first (as the autopilot's HIL bridge does)."""
    ekf.predict(log.imu[tick])
    if tick in log.baro:
        ekf.fuse_baro(log.baro[tick])
    if tick in log.mag:
        ekf.fuse_mag(log.mag[tick])
    if tick in log.gps:
        ekf.fuse_gps(log.gps[tick])


def run(ekf: NavigationEkf, log: SensorLog, record_every: int = 25) -> Estimates:
    """Run the whole log through the filter, recording every ``record_every``-th tick."""
    rec_ticks, pos, vel, quat, cov = [], [], [], [], []
    for k in range(len(log.imu)):
        feed(ekf, log, k)
        if k % record_every == 0:
            rec_ticks.append(k)
            state = ekf.state()
            pos.append(state.pos_ned_m)
            vel.append(state.vel_ned_mps)
            quat.append(state.quat_wxyz)
            cov.append(ekf.covariance)
    return Estimates(np.array(rec_ticks), np.array(pos), np.array(vel), np.array(quat), np.array(cov))


def attitude_errors_rad(truth: Truth, est: Estimates) -> np.ndarray:
    """NED attitude error vectors δθ (m, 3) with R_true = Exp(δθ)·R_est (the filter's convention)."""
    r_est = Rotation.from_quat(est.quat_wxyz[:, [1, 2, 3, 0]]).as_matrix()
    return Rotation.from_matrix(np.einsum("nij,nkj->nik", truth.rot[est.tick], r_est)).as_rotvec()
