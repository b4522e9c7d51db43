"""A small closed-loop flight model for benchmarks: 6-DOF rigid body + motors, the real inner loop, a square.

Not the SITL plant (``sitl/``): a compact stand-in so a benchmark can fly the autopilot's controllers
without processes or sockets. Physics at 1 kHz (semi-implicit Euler): first-order motor lag, eq (10)
thrust and torques, linear drag on air-relative velocity, gravity, a flat ground. The autopilot side
runs the real classes at their rates: position controller at 50 Hz, attitude + rate + allocation at
250 Hz, fed with the true state (optionally with seeded white noise on position and velocity).

The reference horizon and the 50 Hz record come from the controllers' test models
(:mod:`tests.unit.control.closed_loop`, their one home; the product packages import neither).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.control import (
    AttitudeController,
    ControlAllocator,
    PositionController,
    RateController,
    wrench_from_commands,
)
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from flightkit.airframe import Airframe, load_airframe
from flightkit.frames import GRAVITY_MPS2, quat_multiply, quat_to_rotmat
from tests.unit.control.closed_loop import Trace, horizon

PHYSICS_HZ = 1000
INNER_DIV = 4  # 250 Hz
OUTER_DIV = 20  # 50 Hz


# --------------------------------------------------------------------------------------------- reference
@dataclass(frozen=True)
class Segment:
    """A straight move from ``p0`` to ``p1`` (NED m) with a trapezoidal speed profile, then a dwell."""

    t0_s: float
    p0: np.ndarray
    p1: np.ndarray
    speed_mps: float
    accel_mps2: float
    dwell_s: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.p1 - self.p0))

    @property
    def move_s(self) -> float:
        d, v, a = self.length_m, self.speed_mps, self.accel_mps2
        if d < 1e-9:
            return 0.0
        if d < v * v / a:  # triangular
            return 2.0 * math.sqrt(d / a)
        return d / v + v / a

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.move_s + self.dwell_s

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position, velocity, acceleration at absolute time ``t_s`` (during or after it)."""
        d = self.length_m
        if d < 1e-9:
            return self.p0.copy(), np.zeros(3), np.zeros(3)
        u = (self.p1 - self.p0) / d
        a = self.accel_mps2
        v = min(self.speed_mps, math.sqrt(d * a))
        t_acc = v / a
        t_move = self.move_s
        tau = min(max(t_s - self.t0_s, 0.0), t_move)
        if tau < t_acc:
            s, sd, sdd = 0.5 * a * tau * tau, a * tau, a
        elif tau <= t_move - t_acc:
            s, sd, sdd = 0.5 * a * t_acc * t_acc + v * (tau - t_acc), v, 0.0
        else:
            r = t_move - tau
            s, sd, sdd = d - 0.5 * a * r * r, a * r, -a
        if t_s - self.t0_s >= t_move:
            s, sd, sdd = d, 0.0, 0.0
        return self.p0 + u * s, u * sd, u * sdd


@dataclass
class SquareMission:
    """Takeoff to ``alt_m``, hover, a ``side_m`` square at ``speed_mps`` stopping at each corner."""

    side_m: float = 10.0
    alt_m: float = 5.0
    speed_mps: float = 2.0
    accel_mps2: float = 2.0
    climb_mps: float = 3.0
    climb_accel_mps2: float = 3.0
    hover_s: float = 3.0
    dwell_s: float = 1.0
    segments: list[Segment] = field(init=False)

    def __post_init__(self) -> None:
        up = np.array([0.0, 0.0, -self.alt_m])
        s = self.side_m
        corners = [up, up + [s, 0, 0], up + [s, s, 0], up + [0, s, 0], up]
        segs = [Segment(0.0, np.zeros(3), up, self.climb_mps, self.climb_accel_mps2, self.hover_s)]
        for a, b in zip(corners[:-1], corners[1:], strict=True):
            segs.append(Segment(segs[-1].t1_s, a, b, self.speed_mps, self.accel_mps2, self.dwell_s))
        self.segments = segs

    @property
    def duration_s(self) -> float:
        return self.segments[-1].t1_s

    def legs(self) -> list[Segment]:
        """The four horizontal legs."""
        return self.segments[1:]

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        for seg in self.segments:
            if t_s < seg.t1_s:
                return seg.sample(t_s)
        return self.segments[-1].sample(t_s)

    def horizon(self, time_us: int, rows: int, dt_s: float) -> ReferenceHorizon:
        """The reference from ``time_us`` on, ``rows`` samples ``dt_s`` apart, heading north."""
        return horizon(self.sample, time_us, rows, dt_s=dt_s)


# --------------------------------------------------------------------------------------------- plant
class RigidBodyQuad:
    """6-DOF "+" quadrotor with motor lag, eq (10) forces, linear drag and a flat ground at z = 0."""

    def __init__(self, airframe: Airframe, pos_ned_m: np.ndarray | None = None) -> None:
        self.af = airframe
        self.pos = np.zeros(3) if pos_ned_m is None else np.asarray(pos_ned_m, dtype=float).copy()
        self.vel = np.zeros(3)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.rates = np.zeros(3)
        self.rotor_radps = np.zeros(4)
        self.accel = np.zeros(3)
        self.wind_ned_mps = np.zeros(3)
        self._j = np.array([airframe.inertia_xx_kgm2, airframe.inertia_yy_kgm2, airframe.inertia_zz_kgm2])

    def hover_start(self) -> None:
        """Rotors already spinning at hover speed (start in the air)."""
        self.rotor_radps[:] = self.af.hover_rotor_speed_radps

    def step(self, commands: np.ndarray, dt_s: float) -> None:
        af = self.af
        target = np.clip(commands, 0.0, 1.0) * af.rotor_speed_max_radps
        self.rotor_radps += (target - self.rotor_radps) * (1.0 - math.exp(-dt_s / af.motor_time_constant_s))
        thrust, tx, ty, tz = wrench_from_commands(self.rotor_radps / af.rotor_speed_max_radps, af)
        rot = quat_to_rotmat(self.quat)
        v_air = self.vel - self.wind_ned_mps
        drag = np.array(
            [
                af.drag_coeff_xy_n_s_per_m * v_air[0],
                af.drag_coeff_xy_n_s_per_m * v_air[1],
                af.drag_coeff_z_n_s_per_m * v_air[2],
            ]
        )
        force = -thrust * rot[:, 2] - drag
        force[2] += af.mass_kg * GRAVITY_MPS2
        self.accel = force / af.mass_kg
        self.vel += self.accel * dt_s
        self.pos += self.vel * dt_s
        if self.pos[2] > 0.0:  # ground
            self.pos[2] = 0.0
            self.vel[:] = 0.0
            self.accel[:] = 0.0
        w = self.rates
        jw = self._j * w
        wdot = (np.array([tx, ty, tz]) - np.cross(w, jw)) / self._j
        self.rates = w + wdot * dt_s
        ang = self.rates * dt_s
        theta = math.sqrt(float(ang @ ang))
        if theta > 1e-12:
            s = math.sin(theta / 2) / theta
            dq = np.array([math.cos(theta / 2), ang[0] * s, ang[1] * s, ang[2] * s])
            q = quat_multiply(self.quat, dq)
            self.quat = q / math.sqrt(float(q @ q))


# --------------------------------------------------------------------------------------------- loop
def fly(
    controller: PositionController,
    mission: SquareMission,
    airframe: Airframe | None = None,
    *,
    rows: int = 21,
    dt_ref_s: float = 0.05,
    noise_pos_m: float = 0.0,
    noise_vel_mps: float = 0.0,
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    plant_airframe: Airframe | None = None,
    seed: int = 0,
) -> Trace:
    """Fly ``mission`` with ``controller`` from the ground; returns the 50 Hz record (true states)."""
    af = airframe or load_airframe()
    plant = RigidBodyQuad(plant_airframe or af)
    plant.wind_ned_mps = np.array(wind_ned_mps, dtype=float)
    att, rate, alloc = AttitudeController(), RateController(airframe=af), ControlAllocator(airframe=af)
    rng = np.random.default_rng(seed)
    log = Trace()
    steps = int(mission.duration_s * PHYSICS_HZ)
    att_sp: AttitudeThrustSetpoint | None = None
    cmds = np.zeros(4)
    controller.reset(EstimatedState(time_us=0, valid=True), None)
    for k in range(steps):
        time_us = k * (1_000_000 // PHYSICS_HZ)
        if k % INNER_DIV == 0:
            state = EstimatedState(
                time_us=time_us,
                pos_ned_m=plant.pos.copy(),
                vel_ned_mps=plant.vel.copy(),
                quat_wxyz=plant.quat.copy(),
                rates_frd_rps=plant.rates.copy(),
                accel_ned_mps2=plant.accel.copy(),
                valid=True,
            )
            if k % OUTER_DIV == 0:
                est = state
                if noise_pos_m or noise_vel_mps:
                    est = EstimatedState(
                        time_us=time_us,
                        pos_ned_m=state.pos_ned_m + rng.normal(0.0, noise_pos_m, 3),
                        vel_ned_mps=state.vel_ned_mps + rng.normal(0.0, noise_vel_mps, 3),
                        quat_wxyz=state.quat_wxyz,
                        rates_frd_rps=state.rates_frd_rps,
                        accel_ned_mps2=state.accel_ned_mps2,
                        valid=True,
                    )
                ref = mission.horizon(time_us, rows, dt_ref_s)
                att_sp = controller.update(est, ref)
                log.t_s.append(time_us * 1e-6)
                log.pos.append(plant.pos.copy())
                log.vel.append(plant.vel.copy())
                log.ref_pos.append(ref.pos_ned_m[0].copy())
                log.setpoints.append(att_sp)
            assert att_sp is not None
            on_ground = plant.pos[2] >= 0.0 and att_sp.thrust_n < plant.af.mass_kg * GRAVITY_MPS2
            rsp = att.update(state, att_sp)
            tsp = rate.update(state, rsp, integrate=not on_ground)
            res = alloc.allocate(tsp)
            rate.set_saturation(res.saturation_positive, res.saturation_negative)
            cmds = res.commands
        plant.step(cmds, 1.0 / PHYSICS_HZ)
    return log


# --------------------------------------------------------------------------------------------- metrics
def cross_track(log: Trace, mission: SquareMission) -> np.ndarray:
    """Horizontal distance (m) from each leg's line, for the samples taken while a leg is being flown."""
    t, pos = log.array("t_s"), log.array("pos")
    out = []
    for leg in mission.legs():
        sel = (t >= leg.t0_s) & (t < leg.t0_s + leg.move_s)
        u = (leg.p1 - leg.p0)[:2] / leg.length_m
        rel = pos[sel, :2] - leg.p0[:2]
        out.append(np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0]))
    return np.concatenate(out)


def takeoff_metrics(log: Trace, mission: SquareMission) -> tuple[float, float]:
    """Time (s) to reach 95 % of the takeoff altitude and the overshoot (% of it) during the hover."""
    t, pos = log.array("t_s"), log.array("pos")
    alt = -pos[:, 2]
    end = mission.segments[0].t1_s
    sel = t < end
    reached = np.nonzero(alt[sel] >= 0.95 * mission.alt_m)[0]
    t95 = float(t[sel][reached[0]]) if reached.size else math.inf
    overshoot = max(0.0, float(alt[sel].max()) - mission.alt_m) / mission.alt_m * 100.0
    return t95, overshoot
