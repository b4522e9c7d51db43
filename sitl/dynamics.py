"""Rigid-body quadrotor: state and the pure ``step(state, commands, dt)`` (no I/O, no mutation).

Newton-Euler in NED / FRD with the full inertia tensor J:

- ṗ = v
- v̇ = g e3 + R(q) (0, 0, −T) / m + F_drag / m
- q̇ = ½ q ⊗ (0, ω)
- ω̇ = J⁻¹ (τ − ω × J ω)

T and τ come from the rotor speeds through eq (10) (:mod:`flightkit.mixer`); the rotor speeds follow the
first-order motor lag (:mod:`sitl.motors`) exactly. Drag is linear in the air-relative velocity
``v − wind`` expressed in the body: ``F_drag_body = −diag(c_xy, c_xy, c_z) · R(q)ᵀ (v − wind)``.
Integration is classical RK4 on plain floats (measured faster than small numpy arrays), with the
quaternion renormalised after each step. Ground contact: :mod:`sitl.ground`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, Quat, Vec3
from flightkit.mixer import Mixer
from sitl.ground import GROUND_DOWN_M, level_keeping_yaw, pressed_down
from sitl.motors import Motors, RotorSpeeds
from sitl.rotation import ned_to_body

MotorCommands = tuple[float, float, float, float]
"""Normalised commands of motors 1–4, each in [0, 1]."""

ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class PlantState:
    """The plant's true state (frames: NED world with origin at home, FRD body)."""

    pos_ned_m: Vec3 = ZERO3
    vel_ned_mps: Vec3 = ZERO3
    quat_wxyz: Quat = (1.0, 0.0, 0.0, 0.0)  # body FRD -> NED
    rates_frd_rps: Vec3 = ZERO3
    rotor_speeds_radps: RotorSpeeds = (0.0, 0.0, 0.0, 0.0)
    on_ground: bool = True
    touchdown_speed_mps: float = 0.0  # descent speed at the latest touchdown (m/s, down positive)


class QuadrotorModel:
    """The physics of one airframe. ``inertia_kgm2`` (3×3, body FRD) overrides the airframe's
    diagonal tensor, e.g. to test a full one."""

    def __init__(self, airframe: Airframe, inertia_kgm2: np.ndarray | None = None) -> None:
        self.airframe = airframe
        self.mixer = Mixer(airframe)
        self.motors = Motors(airframe)
        inertia = np.asarray(airframe.inertia_kgm2 if inertia_kgm2 is None else inertia_kgm2, dtype=float)
        self._inertia = tuple(float(v) for v in inertia.ravel())
        self._inv_inertia = tuple(float(v) for v in np.linalg.inv(inertia).ravel())
        self._inv_mass = 1.0 / airframe.mass_kg
        self._weight_n = airframe.mass_kg * GRAVITY_MPS2
        self._drag_xy = airframe.drag_coeff_xy_n_s_per_m
        self._drag_z = airframe.drag_coeff_z_n_s_per_m
        self._drag_xy_per_kg = self._drag_xy * self._inv_mass
        self._drag_z_extra_per_kg = (self._drag_z - self._drag_xy) * self._inv_mass
        self._decay_dt_s = -1.0
        self._decay_half = self._decay_full = 0.0

    def step(
        self, state: PlantState, commands: MotorCommands, dt_s: float, wind_ned_mps: Vec3 = ZERO3
    ) -> PlantState:
        """The state ``dt_s`` seconds later with ``commands`` held and the wind constant."""
        if dt_s != self._decay_dt_s:
            self._decay_dt_s = dt_s
            self._decay_half = self.motors.decay(0.5 * dt_s)
            self._decay_full = self.motors.decay(dt_s)
        motors = self.motors
        commanded = motors.commanded_speeds(commands)
        s0 = state.rotor_speeds_radps
        s_half = motors.speeds_after(s0, commanded, self._decay_half)
        s_end = motors.speeds_after(s0, commanded, self._decay_full)
        wrench_end = self._wrench(s_end)
        if state.on_ground and pressed_down(self._weight_n, wrench_end[0], self._drag_z * wind_ned_mps[2]):
            return PlantState(
                state.pos_ned_m, ZERO3, state.quat_wxyz, ZERO3, s_end, True, state.touchdown_speed_mps
            )
        pos, vel, quat, rates = self._rk4(
            state, self._wrench(s0), self._wrench(s_half), wrench_end, dt_s, wind_ned_mps
        )
        if pos[2] > GROUND_DOWN_M:
            return PlantState(
                (pos[0], pos[1], GROUND_DOWN_M), ZERO3, level_keeping_yaw(*quat), ZERO3, s_end, True, vel[2]
            )
        return PlantState(pos, vel, quat, rates, s_end, False, state.touchdown_speed_mps)

    def _wrench(self, speeds: RotorSpeeds) -> tuple[float, float, float, float]:
        s1, s2, s3, s4 = speeds
        return self.mixer.wrench(s1 * s1, s2 * s2, s3 * s3, s4 * s4)

    def _rk4(
        self,
        state: PlantState,
        wrench0: tuple[float, float, float, float],
        wrench_half: tuple[float, float, float, float],
        wrench_end: tuple[float, float, float, float],
        h: float,
        wind: Vec3,
    ) -> tuple[Vec3, Vec3, Quat, Vec3]:
        deriv = self._derivative
        vn, ve, vd = state.vel_ned_mps
        qw, qx, qy, qz = state.quat_wxyz
        p, q, r = state.rates_frd_rps
        wn, we, wd = wind
        hh = 0.5 * h
        k1 = deriv(vn, ve, vd, qw, qx, qy, qz, p, q, r, *wrench0, wn, we, wd)
        v2n, v2e, v2d = vn + hh * k1[0], ve + hh * k1[1], vd + hh * k1[2]
        k2 = deriv(
            v2n, v2e, v2d, qw + hh * k1[3], qx + hh * k1[4], qy + hh * k1[5], qz + hh * k1[6],
            p + hh * k1[7], q + hh * k1[8], r + hh * k1[9], *wrench_half, wn, we, wd,
        )
        v3n, v3e, v3d = vn + hh * k2[0], ve + hh * k2[1], vd + hh * k2[2]
        k3 = deriv(
            v3n, v3e, v3d, qw + hh * k2[3], qx + hh * k2[4], qy + hh * k2[5], qz + hh * k2[6],
            p + hh * k2[7], q + hh * k2[8], r + hh * k2[9], *wrench_half, wn, we, wd,
        )
        v4n, v4e, v4d = vn + h * k3[0], ve + h * k3[1], vd + h * k3[2]
        k4 = deriv(
            v4n, v4e, v4d, qw + h * k3[3], qx + h * k3[4], qy + h * k3[5], qz + h * k3[6],
            p + h * k3[7], q + h * k3[8], r + h * k3[9], *wrench_end, wn, we, wd,
        )
        h6 = h / 6.0
        x = [
            x0 + h6 * (a + 2.0 * (b + c) + d)
            for x0, a, b, c, d in zip((vn, ve, vd, qw, qx, qy, qz, p, q, r), k1, k2, k3, k4, strict=True)
        ]
        px, py, pz = state.pos_ned_m
        pos = (
            px + h6 * (vn + 2.0 * (v2n + v3n) + v4n),
            py + h6 * (ve + 2.0 * (v2e + v3e) + v4e),
            pz + h6 * (vd + 2.0 * (v2d + v3d) + v4d),
        )
        qw, qx, qy, qz = x[3], x[4], x[5], x[6]
        n = (qw * qw + qx * qx + qy * qy + qz * qz) ** -0.5
        return pos, (x[0], x[1], x[2]), (qw * n, qx * n, qy * n, qz * n), (x[7], x[8], x[9])

    def _derivative(
        self, vn: float, ve: float, vd: float, qw: float, qx: float, qy: float, qz: float,
        p: float, q: float, r: float, thrust: float, tx: float, ty: float, tz: float,
        wn: float, we: float, wd: float,
    ) -> tuple[float, ...]:
        """Time derivative of (velocity, quaternion, rates) at the given state, wrench (N, N m) and
        wind (m/s); the position's is the velocity itself."""
        # body z axis in NED: the third column of R(q)
        zx = 2.0 * (qx * qz + qw * qy)
        zy = 2.0 * (qy * qz - qw * qx)
        zz = 1.0 - 2.0 * (qx * qx + qy * qy)
        an = vn - wn
        ae = ve - we
        ad = vd - wd
        cxy = self._drag_xy_per_kg
        along_z = -thrust * self._inv_mass - (zx * an + zy * ae + zz * ad) * self._drag_z_extra_per_kg
        i0, i1, i2, i3, i4, i5, i6, i7, i8 = self._inertia
        hx = i0 * p + i1 * q + i2 * r
        hy = i3 * p + i4 * q + i5 * r
        hz = i6 * p + i7 * q + i8 * r
        mx = tx - (q * hz - r * hy)
        my = ty - (r * hx - p * hz)
        mz = tz - (p * hy - q * hx)
        j0, j1, j2, j3, j4, j5, j6, j7, j8 = self._inv_inertia
        return (
            along_z * zx - cxy * an,
            along_z * zy - cxy * ae,
            along_z * zz - cxy * ad + GRAVITY_MPS2,
            0.5 * (-qx * p - qy * q - qz * r),
            0.5 * (qw * p + qy * r - qz * q),
            0.5 * (qw * q - qx * r + qz * p),
            0.5 * (qw * r + qx * q - qy * p),
            j0 * mx + j1 * my + j2 * mz,
            j3 * mx + j4 * my + j5 * mz,
            j6 * mx + j7 * my + j8 * mz,
        )

    def specific_force_frd(self, state: PlantState, wind_ned_mps: Vec3 = ZERO3) -> Vec3:
        """What an ideal accelerometer reads (m/s², body FRD): (a − g) rotated into the body.

        About (0, 0, −9.81) at rest on level ground and (0, 0, −T/m) in drag-free flight.
        """
        if state.on_ground:
            return ned_to_body(state.quat_wxyz, (0.0, 0.0, -GRAVITY_MPS2))
        vn, ve, vd = state.vel_ned_mps
        wn, we, wd = wind_ned_mps
        ax, ay, az = ned_to_body(state.quat_wxyz, (vn - wn, ve - we, vd - wd))
        thrust = self._wrench(state.rotor_speeds_radps)[0]
        inv_m = self._inv_mass
        cxy = self._drag_xy
        return (-cxy * ax * inv_m, -cxy * ay * inv_m, (-thrust - self._drag_z * az) * inv_m)
