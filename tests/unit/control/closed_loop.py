"""The small closed-loop models for the controllers' unit tests (no sitl/, no sockets); nothing outside
tests/ imports this (the benchmarks fly the real plant, :mod:`bench.sim_flight`).

``PointMassQuad``: translational point mass whose body z axis follows the attitude setpoint with a
first-order lag (the attitude loop) and whose thrust follows with a motor lag; optional linear drag,
a constant external force and a mass different from the controllers' nominal one. ``fly_position``
runs a position controller on it at 50 Hz with the plant at 250 Hz. ``RotationalPlant`` is the
rotational rigid body with motors, for the attitude + rate + allocation loop. ``RefFn`` / ``horizon``
turn a reference trajectory into the controllers' ``ReferenceHorizon``; ``Trace`` is a 50 Hz record
of a closed-loop run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from autopilot.control import PositionController, wrench_from_commands
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from flightkit.airframe import Airframe, load_airframe
from flightkit.frames import GRAVITY_MPS2, quat_from_rotmat, quat_multiply, quat_to_rotmat

PLANT_DT_S = 0.004
STEPS_PER_CONTROL = 5  # 250 Hz plant, 50 Hz position controller
REF_DT_S = 0.05


def body_quat(z_axis: np.ndarray, yaw_rad: float = 0.0) -> np.ndarray:
    """An attitude with body z along ``z_axis`` (NED) and heading ``yaw_rad``."""
    z = z_axis / np.linalg.norm(z_axis)
    y_c = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    x = np.cross(y_c, z)
    x /= np.linalg.norm(x)
    return quat_from_rotmat(np.column_stack([x, np.cross(z, x), z]))


@dataclass
class PointMassQuad:
    """Point mass + attitude lag + thrust lag (NED)."""

    mass_kg: float = 0.8
    tau_att_s: float = 0.16
    tau_thrust_s: float = 0.03
    drag_per_s: float = 0.0
    force_ned_n: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pos: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -5.0]))
    vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    z_body: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    thrust_n: float = 0.8 * GRAVITY_MPS2
    accel: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def step(self, sp: AttitudeThrustSetpoint, dt_s: float) -> None:
        z_sp = quat_to_rotmat(sp.quat_wxyz)[:, 2]
        self.z_body = self.z_body + (z_sp - self.z_body) * (dt_s / self.tau_att_s)
        self.z_body /= np.linalg.norm(self.z_body)
        self.thrust_n += (sp.thrust_n - self.thrust_n) * (dt_s / self.tau_thrust_s)
        f = -self.thrust_n * self.z_body + self.force_ned_n - self.drag_per_s * self.mass_kg * self.vel
        self.accel = f / self.mass_kg + np.array([0.0, 0.0, GRAVITY_MPS2])
        self.vel = self.vel + self.accel * dt_s
        self.pos = self.pos + self.vel * dt_s

    def state(self, time_us: int) -> EstimatedState:
        return EstimatedState(
            time_us=time_us,
            pos_ned_m=self.pos.copy(),
            vel_ned_mps=self.vel.copy(),
            quat_wxyz=body_quat(self.z_body),
            accel_ned_mps2=self.accel.copy(),
            valid=True,
        )


RefFn = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def hold(pos_ned_m: np.ndarray) -> RefFn:
    """A constant position reference."""
    p = np.asarray(pos_ned_m, dtype=float)
    return lambda t: (p.copy(), np.zeros(3), np.zeros(3))


def straight_leg(
    start: np.ndarray, direction: np.ndarray, speed_mps: float, accel_mps2: float, t_start_s: float = 1.0
) -> RefFn:
    """Hold ``start``, then from ``t_start_s`` accelerate along ``direction`` to ``speed_mps`` and keep it."""
    p0 = np.asarray(start, dtype=float)
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    t_acc = speed_mps / accel_mps2

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = t - t_start_s
        if tau <= 0.0:
            return p0.copy(), np.zeros(3), np.zeros(3)
        if tau < t_acc:
            return p0 + u * 0.5 * accel_mps2 * tau**2, u * accel_mps2 * tau, u * accel_mps2
        s = 0.5 * accel_mps2 * t_acc**2 + speed_mps * (tau - t_acc)
        return p0 + u * s, u * speed_mps, np.zeros(3)

    return ref


def horizon(
    ref: RefFn, time_us: int, rows: int = 21, yaw_rad: float = 0.0, dt_s: float = REF_DT_S
) -> ReferenceHorizon:
    """Sample ``ref`` at ``rows`` instants spaced ``dt_s`` from ``time_us``, at a constant heading."""
    t0 = time_us * 1e-6
    pos, vel, acc = (np.empty((rows, 3)) for _ in range(3))
    for k in range(rows):
        pos[k], vel[k], acc[k] = ref(t0 + k * dt_s)
    return ReferenceHorizon(time_us, dt_s, pos, vel, acc, np.full(rows, yaw_rad))


@dataclass
class Trace:
    """50 Hz samples of a closed-loop run (NED; the setpoint the controller gave at each sample)."""

    t_s: list[float] = field(default_factory=list)
    pos: list[np.ndarray] = field(default_factory=list)
    vel: list[np.ndarray] = field(default_factory=list)
    ref_pos: list[np.ndarray] = field(default_factory=list)
    setpoints: list[AttitudeThrustSetpoint] = field(default_factory=list)

    def array(self, name: str) -> np.ndarray:
        return np.array(getattr(self, name))


def fly_position(
    controller: PositionController,
    plant: PointMassQuad,
    ref: RefFn,
    duration_s: float,
    *,
    t0_us: int = 0,
    rows: int = 21,
) -> Trace:
    """Run ``controller`` on ``plant`` for ``duration_s`` (50 Hz control, 250 Hz plant)."""
    trace = Trace()
    period_us = round(STEPS_PER_CONTROL * PLANT_DT_S * 1e6)
    for i in range(round(duration_s * 50)):
        time_us = t0_us + i * period_us
        h = horizon(ref, time_us, rows)
        sp = controller.update(plant.state(time_us), h)
        trace.t_s.append(time_us * 1e-6)
        trace.pos.append(plant.pos.copy())
        trace.vel.append(plant.vel.copy())
        trace.ref_pos.append(h.pos_ned_m[0].copy())
        trace.setpoints.append(sp)
        for _ in range(STEPS_PER_CONTROL):
            plant.step(sp, PLANT_DT_S)
    return trace


class RotationalPlant:
    """Rotational rigid body (FRD) driven by four motors with first-order lag, eq (10) torques."""

    def __init__(self, airframe: Airframe | None = None) -> None:
        self.af = airframe or load_airframe()
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.rates = np.zeros(3)
        self.rotor_cmd = np.full(4, self.af.hover_rotor_speed_radps / self.af.rotor_speed_max_radps)
        self._j = np.array([self.af.inertia_xx_kgm2, self.af.inertia_yy_kgm2, self.af.inertia_zz_kgm2])

    def step(self, commands: np.ndarray, dt_s: float) -> None:
        self.rotor_cmd += (np.asarray(commands) - self.rotor_cmd) * (
            1.0 - math.exp(-dt_s / self.af.motor_time_constant_s)
        )
        _, tx, ty, tz = wrench_from_commands(self.rotor_cmd, self.af)
        w = self.rates
        self.rates = w + (np.array([tx, ty, tz]) - np.cross(w, self._j * w)) / self._j * dt_s
        half = 0.5 * self.rates * dt_s
        q = quat_multiply(self.quat, np.array([1.0, *half]))
        self.quat = q / np.linalg.norm(q)

    def state(self, time_us: int) -> EstimatedState:
        return EstimatedState(
            time_us=time_us, quat_wxyz=self.quat.copy(), rates_frd_rps=self.rates.copy(), valid=True
        )
