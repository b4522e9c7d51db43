"""A square flown with the attitude MPC as inner loop, on the SITL plant model: the problems it solves.

The shared PID position loop (50 Hz) turns a square reference into attitude + thrust setpoints; the
:class:`AttitudeMpcController` (250 Hz) turns those into thrust and torques, the allocator into motor
commands, and :class:`sitl.dynamics.QuadrotorModel` (1 kHz, motor lag, drag) flies them. The
controllers see the true state with seeded white noise, so every QP differs. A step whose solve
fails is flown with the PID inner loop (attitude P + rate PID) and the MPC is told so, as the
autopilot's slot does. ``PID_INNER`` flies the same square with the PID inner loop throughout.

The reference: from a hover at the first corner, straight legs with a trapezoidal speed profile
(``speed_mps``, ``accel_mps2``), a dwell at each corner; heading fixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.control import (
    AllocationConfig,
    AttitudeController,
    ControlAllocator,
    PidPositionController,
    RateController,
)
from autopilot.control.mpc_attitude import CONSTRAINT_KINDS, AttitudeMpcConfig, AttitudeMpcController
from autopilot.topics import EstimatedState, ReferenceHorizon
from flightkit.airframe import load_airframe
from flightkit.frames import quat_from_rotvec, quat_multiply
from sitl.dynamics import PlantState, QuadrotorModel

PHYSICS_DT_S = 0.001
PHYSICS_PER_FRAME = 4  # 250 Hz frames
FRAMES_PER_POSITION_STEP = 5  # 50 Hz position loop
REF_DT_S = 0.05
REF_ROWS = 21


@dataclass(frozen=True)
class Square:
    """A square of side ``side_m`` at ``alt_m`` (NED, starting at the origin corner, north first)."""

    side_m: float = 10.0
    alt_m: float = 5.0
    speed_mps: float = 2.0
    accel_mps2: float = 2.0
    dwell_s: float = 1.0
    start_s: float = 1.0

    @property
    def corners(self) -> np.ndarray:
        s, z = self.side_m, -self.alt_m
        return np.array([[0.0, 0.0, z], [s, 0.0, z], [s, s, z], [0.0, s, z], [0.0, 0.0, z]])

    def _leg_s(self) -> tuple[float, float, float]:
        """Length covered while accelerating, the top speed and the whole leg's duration."""
        v, a, d = self.speed_mps, self.accel_mps2, self.side_m
        if d < v * v / a:
            v = math.sqrt(d * a)
        return v * v / (2.0 * a), v, d / v + v / a

    @property
    def duration_s(self) -> float:
        return self.start_s + 4.0 * (self._leg_s()[2] + self.dwell_s)

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position, velocity and acceleration (NED) at ``t_s``."""
        corners = self.corners
        d_acc, v, leg_s = self._leg_s()
        a = self.accel_mps2
        tau = t_s - self.start_s
        for i in range(4):
            p0, p1 = corners[i], corners[i + 1]
            u = (p1 - p0) / self.side_m
            if tau < 0.0:
                return p0.copy(), np.zeros(3), np.zeros(3)
            if tau < leg_s:
                t_dec = leg_s - v / a
                if tau < v / a:
                    s, sv, sa = 0.5 * a * tau * tau, a * tau, a
                elif tau < t_dec:
                    s, sv, sa = d_acc + v * (tau - v / a), v, 0.0
                else:
                    r = leg_s - tau
                    s, sv, sa = self.side_m - 0.5 * a * r * r, a * r, -a
                return p0 + u * s, u * sv, u * sa
            tau -= leg_s
            if tau < self.dwell_s:
                return p1.copy(), np.zeros(3), np.zeros(3)
            tau -= self.dwell_s
        return corners[-1].copy(), np.zeros(3), np.zeros(3)

    def horizon(self, time_us: int) -> ReferenceHorizon:
        t0 = time_us * 1e-6
        pos, vel, acc = (np.empty((REF_ROWS, 3)) for _ in range(3))
        for k in range(REF_ROWS):
            pos[k], vel[k], acc[k] = self.at(t0 + k * REF_DT_S)
        return ReferenceHorizon(time_us, REF_DT_S, pos, vel, acc, np.zeros(REF_ROWS))


NOMINAL = Square()
"""The 10 m square at 2 m/s (accelerations 2 m/s²), as the controller benchmark flies it."""

AGGRESSIVE = Square(side_m=20.0, speed_mps=7.0, accel_mps2=6.0)
"""A 20 m square at 7 m/s with 6 m/s² accelerations: the tilt limit and the body-rate bounds are reached."""


@dataclass
class FlightLog:
    """What one square flight produced."""

    solve_times_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    active_counts: tuple[int, ...] = (0,) * len(CONSTRAINT_KINDS)
    solves: int = 0
    failures: int = 0
    pos_ned_m: list[np.ndarray] = field(default_factory=list)  # at 50 Hz
    ref_ned_m: list[np.ndarray] = field(default_factory=list)
    rates_max_rps: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def tracking_rmse_m(self) -> float:
        """RMS distance from the reference position (m), true position, at 50 Hz."""
        err = np.array(self.pos_ned_m) - np.array(self.ref_ned_m)
        return float(np.sqrt(np.mean(np.sum(err * err, axis=1))))

    @property
    def height_rmse_m(self) -> float:
        """RMS height error (m), true position, at 50 Hz."""
        err = np.array(self.pos_ned_m)[:, 2] - np.array(self.ref_ned_m)[:, 2]
        return float(np.sqrt(np.mean(err * err)))


def fly_square(
    square: Square, seed: int, mpc_config: AttitudeMpcConfig | None, *, pass_reference: bool = False
) -> FlightLog:
    """Fly ``square``; ``mpc_config=None`` flies the PID inner loop throughout. With
    ``pass_reference`` the MPC also gets the reference horizon (its vertical reference)."""
    airframe = load_airframe()
    allocation = AllocationConfig()
    plant = QuadrotorModel(airframe)
    allocator = ControlAllocator(allocation, airframe)
    position = PidPositionController(None, None, airframe)
    attitude, rate = AttitudeController(), RateController(None, airframe)
    mpc = None if mpc_config is None else AttitudeMpcController(mpc_config, airframe, allocation)
    rng = np.random.default_rng(seed)
    hover = airframe.hover_rotor_speed_radps
    state = PlantState(
        pos_ned_m=tuple(square.corners[0]), rotor_speeds_radps=(hover,) * 4, on_ground=False
    )
    log = FlightLog()
    setpoint = ref = None
    frames = round(square.duration_s / (PHYSICS_DT_S * PHYSICS_PER_FRAME))
    for frame in range(frames):
        time_us = frame * round(PHYSICS_DT_S * PHYSICS_PER_FRAME * 1e6)
        est = _noisy_estimate(state, time_us, rng)
        if frame % FRAMES_PER_POSITION_STEP == 0:
            ref = square.horizon(time_us)
            setpoint = position.update(est, ref)
            log.pos_ned_m.append(np.array(state.pos_ned_m))
            log.ref_ned_m.append(ref.pos_ned_m[0].copy())
        assert setpoint is not None and ref is not None
        torque_sp = None
        if mpc is not None:
            torque_sp = mpc.update(est, setpoint, ref if pass_reference else None)
            d = mpc.diagnostics
            log.solve_times_s.append(d.last_solve_time_s)
            log.iterations.append(d.last_iterations)
        if torque_sp is None or not mpc.diagnostics.last_ok:
            torque_sp = rate.update(est, attitude.update(est, setpoint))
            if mpc is not None:
                mpc.reset(est, torque_sp)
        elif mpc is not None:
            rate.reset()
        result = allocator.allocate(torque_sp)
        rate.set_saturation(result.saturation_positive, result.saturation_negative)
        commands = tuple(float(c) for c in result.commands)
        for _ in range(PHYSICS_PER_FRAME):
            state = plant.step(state, commands, PHYSICS_DT_S)  # type: ignore[arg-type]
        log.rates_max_rps = np.maximum(log.rates_max_rps, np.abs(state.rates_frd_rps))
    if mpc is not None:
        d = mpc.diagnostics
        log.solves, log.failures, log.active_counts = d.solves, d.failures, d.active_counts
    return log


def _noisy_estimate(state: PlantState, time_us: int, rng: np.random.Generator) -> EstimatedState:
    """The true state with white noise: 0.02 m, 0.03 m/s, 0.003 rad attitude, 0.01 rad/s rates."""
    quat = quat_multiply(np.array(state.quat_wxyz), quat_from_rotvec(rng.normal(0.0, 0.003, 3)))
    return EstimatedState(
        time_us=time_us,
        pos_ned_m=np.array(state.pos_ned_m) + rng.normal(0.0, 0.02, 3),
        vel_ned_mps=np.array(state.vel_ned_mps) + rng.normal(0.0, 0.03, 3),
        quat_wxyz=quat / np.linalg.norm(quat),
        rates_frd_rps=np.array(state.rates_frd_rps) + rng.normal(0.0, 0.01, 3),
        valid=True,
    )


def kinds_share(log: FlightLog) -> dict[str, float]:
    """Share of solves with each constraint kind active."""
    return {
        str(kind.name).lower(): (count / log.solves if log.solves else 0.0)
        for kind, count in zip(CONSTRAINT_KINDS, log.active_counts, strict=True)
    }
