"""Rigid-body quadrotor: state and the pure ``step(state, commands, dt)`` (no I/O, no mutation).

Newton-Euler in NED / FRD with the full inertia tensor J:

- ṗ = v
- v̇ = g e3 + R(q) (0, 0, −T) / m + F_drag / m
- q̇ = ½ q ⊗ (0, ω)
- ω̇ = J⁻¹ (τ − ω × J ω)

The state is that of the centre of gravity, the origin of the body frame. T and τ (about the CoG)
come from the rotor speeds through eq (10) (:mod:`flightkit.mixer`); the rotor speeds follow the
first-order motor lag (:mod:`sitl.motors`) exactly. Drag is linear in the air-relative velocity
``v − wind`` expressed in the body: ``F_drag_body = −diag(c_xy, c_xy, c_z) · R(q)ᵀ (v − wind)``.
Integration is classical RK4 on plain floats, compiled with numba (``cache=True``: compiled once per
install, then loaded from ``__pycache__``) to the same IEEE operations in the same order as the Python
it replaced, so a seed flies the same flight; the quaternion is renormalised after each step. Ground
contact: :mod:`sitl.ground`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, Quat, Vec3
from flightkit.mixer import Mixer, wrench
from sitl.ground import GROUND_DOWN_M, level_keeping_yaw, pressed_down
from sitl.motors import Motors, RotorSpeeds, commanded_speed, speeds_after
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
    diagonal tensor, e.g. to test a full one; ``cg_offset_frd_m`` puts the centre of gravity off the
    rotors' geometric centre (body FRD, m; :mod:`flightkit.mixer`)."""

    def __init__(
        self, airframe: Airframe, inertia_kgm2: np.ndarray | None = None, cg_offset_frd_m: Vec3 = ZERO3
    ) -> None:
        self.airframe = airframe
        self.mixer = Mixer(airframe, cg_offset_frd_m)
        self.motors = Motors(airframe)
        inertia = np.asarray(airframe.inertia_kgm2 if inertia_kgm2 is None else inertia_kgm2, dtype=float)
        self._inv_mass = 1.0 / airframe.mass_kg
        self._weight_n = airframe.mass_kg * GRAVITY_MPS2
        self._drag_xy = airframe.drag_coeff_xy_n_s_per_m
        self._drag_z = airframe.drag_coeff_z_n_s_per_m
        m = self.mixer
        self._constants = np.array([  # the order _step reads them in
            self._inv_mass, self._drag_xy * self._inv_mass, (self._drag_z - self._drag_xy) * self._inv_mass,
            self._weight_n, self._drag_z, self.motors.speed_max_radps,
            m.thrust_coeff_n_s2, m.arm_thrust_coeff_nm_s2, m.drag_torque_coeff_nm_s2,
            *inertia.ravel().tolist(), *np.linalg.inv(inertia).ravel().tolist(),
            m.cg_offset_frd_m[0], m.cg_offset_frd_m[1],
        ])
        self._decay_dt_s = -1.0
        self._decay_half = self._decay_full = 0.0
        # load the compiled steps now (numba sets itself up at the first call, ~0.5 s), not in the first frame
        self.steps(PlantState(), (0.0, 0.0, 0.0, 0.0), 1e-3, np.zeros((0, 3)), np.zeros(0))

    def step(
        self, state: PlantState, commands: MotorCommands, dt_s: float, wind_ned_mps: Vec3 = ZERO3
    ) -> PlantState:
        """The state ``dt_s`` seconds later with ``commands`` held and the wind constant."""
        self._set_decay(dt_s)
        s = state
        return PlantState(*_step(
            s.pos_ned_m, s.vel_ned_mps, s.quat_wxyz, s.rates_frd_rps, s.rotor_speeds_radps, s.on_ground,
            s.touchdown_speed_mps, commands, dt_s, wind_ned_mps, self._decay_half, self._decay_full,
            self._constants,
        ))

    def steps(
        self, state: PlantState, commands: MotorCommands, dt_s: float, winds_ned_mps: np.ndarray,
        touchdown_speeds_mps: np.ndarray,
    ) -> tuple[PlantState, int]:
        """:meth:`step` once per row of ``winds_ned_mps`` (n×3, the wind of each step) in one compiled
        call; the last state and how many touchdowns happened, whose descent speeds (m/s) are written
        to the front of ``touchdown_speeds_mps`` (n)."""
        self._set_decay(dt_s)
        s = state
        *fields, touchdowns = _steps(
            s.pos_ned_m, s.vel_ned_mps, s.quat_wxyz, s.rates_frd_rps, s.rotor_speeds_radps, s.on_ground,
            s.touchdown_speed_mps, commands, dt_s, winds_ned_mps, self._decay_half, self._decay_full,
            self._constants, touchdown_speeds_mps,
        )
        return PlantState(*fields), touchdowns

    def _set_decay(self, dt_s: float) -> None:
        if dt_s != self._decay_dt_s:
            self._decay_dt_s = dt_s
            self._decay_half = self.motors.decay(0.5 * dt_s)
            self._decay_full = self.motors.decay(dt_s)

    def _wrench(self, speeds: RotorSpeeds) -> tuple[float, float, float, float]:
        s1, s2, s3, s4 = speeds
        return self.mixer.wrench(s1 * s1, s2 * s2, s3 * s3, s4 * s4)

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


_StepResult = tuple[Vec3, Vec3, Quat, Vec3, RotorSpeeds, bool, float]


@njit(cache=True)
def _step(
    pos: Vec3, vel: Vec3, quat: Quat, rates: Vec3, speeds: RotorSpeeds, on_ground: bool,
    touchdown_speed_mps: float, commands: MotorCommands, h: float, wind: Vec3, decay_half: float,
    decay_full: float, k: np.ndarray,
) -> _StepResult:
    """:meth:`QuadrotorModel.step` on plain values, compiled: the fields of the state ``h`` seconds
    later (``decay_*``: the motor lag's factors over h/2 and h; ``k``: the model's constants)."""
    w_max, b, lb, d, cx, cy = k[5], k[6], k[7], k[8], k[27], k[28]
    commanded = (
        commanded_speed(commands[0], w_max), commanded_speed(commands[1], w_max),
        commanded_speed(commands[2], w_max), commanded_speed(commands[3], w_max),
    )
    s_half = speeds_after(speeds, commanded, decay_half)
    s_end = speeds_after(speeds, commanded, decay_full)
    w0 = wrench(b, lb, d, cx, cy, speeds[0] * speeds[0], speeds[1] * speeds[1], speeds[2] * speeds[2],
                speeds[3] * speeds[3])
    wh = wrench(b, lb, d, cx, cy, s_half[0] * s_half[0], s_half[1] * s_half[1], s_half[2] * s_half[2],
                s_half[3] * s_half[3])
    we = wrench(b, lb, d, cx, cy, s_end[0] * s_end[0], s_end[1] * s_end[1], s_end[2] * s_end[2],
                s_end[3] * s_end[3])
    wn, ww, wd = wind
    if on_ground and pressed_down(k[3], we[0], k[4] * wd):
        return pos, ZERO3, quat, ZERO3, s_end, True, touchdown_speed_mps
    vn, ve, vd = vel
    qw, qx, qy, qz = quat
    p, q, r = rates
    hh = 0.5 * h
    k1 = _derivative(vn, ve, vd, qw, qx, qy, qz, p, q, r, w0, wn, ww, wd, k)
    v2n, v2e, v2d = vn + hh * k1[0], ve + hh * k1[1], vd + hh * k1[2]
    k2 = _derivative(
        v2n, v2e, v2d, qw + hh * k1[3], qx + hh * k1[4], qy + hh * k1[5], qz + hh * k1[6],
        p + hh * k1[7], q + hh * k1[8], r + hh * k1[9], wh, wn, ww, wd, k,
    )
    v3n, v3e, v3d = vn + hh * k2[0], ve + hh * k2[1], vd + hh * k2[2]
    k3 = _derivative(
        v3n, v3e, v3d, qw + hh * k2[3], qx + hh * k2[4], qy + hh * k2[5], qz + hh * k2[6],
        p + hh * k2[7], q + hh * k2[8], r + hh * k2[9], wh, wn, ww, wd, k,
    )
    v4n, v4e, v4d = vn + h * k3[0], ve + h * k3[1], vd + h * k3[2]
    k4 = _derivative(
        v4n, v4e, v4d, qw + h * k3[3], qx + h * k3[4], qy + h * k3[5], qz + h * k3[6],
        p + h * k3[7], q + h * k3[8], r + h * k3[9], we, wn, ww, wd, k,
    )
    h6 = h / 6.0
    px, py, pz = pos
    new_pos = (
        px + h6 * (vn + 2.0 * (v2n + v3n) + v4n),
        py + h6 * (ve + 2.0 * (v2e + v3e) + v4e),
        pz + h6 * (vd + 2.0 * (v2d + v3d) + v4d),
    )
    new_vel = (
        vn + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        ve + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        vd + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
    )
    nw = qw + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
    nx = qx + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
    ny = qy + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
    nz = qz + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
    new_rates = (
        p + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
        q + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
        r + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
    )
    n = (nw * nw + nx * nx + ny * ny + nz * nz) ** -0.5
    new_quat = (nw * n, nx * n, ny * n, nz * n)
    if new_pos[2] > GROUND_DOWN_M:
        landed = (new_pos[0], new_pos[1], GROUND_DOWN_M)
        return landed, ZERO3, level_keeping_yaw(*new_quat), ZERO3, s_end, True, new_vel[2]
    return new_pos, new_vel, new_quat, new_rates, s_end, False, touchdown_speed_mps


@njit(cache=True)
def _steps(
    pos: Vec3, vel: Vec3, quat: Quat, rates: Vec3, speeds: RotorSpeeds, on_ground: bool,
    touchdown_speed_mps: float, commands: MotorCommands, h: float, winds: np.ndarray, decay_half: float,
    decay_full: float, k: np.ndarray, touchdown_speeds: np.ndarray,
) -> tuple[Vec3, Vec3, Quat, Vec3, RotorSpeeds, bool, float, int]:
    """:func:`_step` once per row of ``winds``; the last state's fields and the number of touchdowns
    (their speeds written to ``touchdown_speeds``)."""
    touchdowns = 0
    for i in range(winds.shape[0]):
        was_on_ground = on_ground
        pos, vel, quat, rates, speeds, on_ground, touchdown_speed_mps = _step(
            pos, vel, quat, rates, speeds, on_ground, touchdown_speed_mps, commands, h,
            (winds[i, 0], winds[i, 1], winds[i, 2]), decay_half, decay_full, k,
        )
        if on_ground and not was_on_ground:
            touchdown_speeds[touchdowns] = touchdown_speed_mps
            touchdowns += 1
    return pos, vel, quat, rates, speeds, on_ground, touchdown_speed_mps, touchdowns


@njit(cache=True)
def _derivative(
    vn: float, ve: float, vd: float, qw: float, qx: float, qy: float, qz: float,
    p: float, q: float, r: float, wrench_: tuple[float, float, float, float],
    wn: float, we: float, wd: float, k: np.ndarray,
) -> tuple[float, ...]:
    """Time derivative of (velocity, quaternion, rates) at the given state, wrench (N, N m) and
    wind (m/s); the position's is the velocity itself."""
    thrust, tx, ty, tz = wrench_
    inv_mass, cxy, cz_extra = k[0], k[1], k[2]
    # body z axis in NED: the third column of R(q)
    zx = 2.0 * (qx * qz + qw * qy)
    zy = 2.0 * (qy * qz - qw * qx)
    zz = 1.0 - 2.0 * (qx * qx + qy * qy)
    an = vn - wn
    ae = ve - we
    ad = vd - wd
    along_z = -thrust * inv_mass - (zx * an + zy * ae + zz * ad) * cz_extra
    hx = k[9] * p + k[10] * q + k[11] * r
    hy = k[12] * p + k[13] * q + k[14] * r
    hz = k[15] * p + k[16] * q + k[17] * r
    mx = tx - (q * hz - r * hy)
    my = ty - (r * hx - p * hz)
    mz = tz - (p * hy - q * hx)
    return (
        along_z * zx - cxy * an,
        along_z * zy - cxy * ae,
        along_z * zz - cxy * ad + GRAVITY_MPS2,
        0.5 * (-qx * p - qy * q - qz * r),
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q - qx * r + qz * p),
        0.5 * (qw * r + qx * q - qy * p),
        k[18] * mx + k[19] * my + k[20] * mz,
        k[21] * mx + k[22] * my + k[23] * mz,
        k[24] * mx + k[25] * my + k[26] * mz,
    )
