"""The nominal navigation state, its strapdown propagation, and the error-state model around it.

Error state δx (true minus estimate), 16 elements:

====== ======== ===================================================== ==========
index  name     meaning                                               unit
====== ======== ===================================================== ==========
0-2    δp       NED position                                          m
3-5    δv       NED velocity                                          m/s
6-8    δθ       attitude, a small rotation in NED: R_true = Exp(δθ) R  rad
9-11   δb_g     gyro bias                                             rad/s
12-14  δb_a     accelerometer bias                                    m/s²
15     δo       barometer offset (pressure altitude minus height)     m
====== ======== ===================================================== ==========

Continuous error dynamics (ã = accel − b_a, ω̃ = gyro − b_g, R body FRD → NED):
δṗ = δv;  δv̇ = −[R ã]× δθ − R δb_a − R n_a;  δθ̇ = −R δb_g − R n_g;  δḃ_g, δḃ_a, δȯ = random walks.
Discretised over an interval T of IMU steps to first order, F = I + A·T (plus ½T² in the position
rows); the IMU white noise is isotropic, so Q is diagonal.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.estimation.config import EkfConfig
from flightkit.frames import GRAVITY_MPS2, skew

POS = slice(0, 3)
VEL = slice(3, 6)
ATT = slice(6, 9)
GYRO_BIAS = slice(9, 12)
ACCEL_BIAS = slice(12, 15)
BARO_OFFSET = 15
N_ERROR = 16


class NominalState:
    """Position, velocity, attitude, IMU biases and baro offset, propagated by the IMU (strapdown)."""

    def __init__(self) -> None:
        self.pos_ned_m = np.zeros(3)
        self.vel_ned_mps = np.zeros(3)
        self.quat_wxyz = np.array([1.0, 0.0, 0.0, 0.0])  # body FRD → NED
        self.gyro_bias_rps = np.zeros(3)
        self.accel_bias_mps2 = np.zeros(3)
        self.baro_offset_m = 0.0  # pressure altitude AMSL minus height above the origin
        self.rot = np.eye(3)  # R(quat_wxyz) at the start of the last propagation step
        self.specific_force_ned_mps2 = np.array([0.0, 0.0, -GRAVITY_MPS2])  # R·ã of the last step
        self.accel_ned_mps2 = np.zeros(3)  # kinematic acceleration of the last step
        self.rates_frd_rps = np.zeros(3)  # gyro minus bias of the last step

    def propagate(self, gyro_frd_rps: np.ndarray, accel_frd_mps2: np.ndarray, dt_s: float) -> None:
        """Integrate one IMU interval of ``dt_s`` seconds (plain floats: this runs at the IMU rate).

        The specific force is rotated with the mid-interval attitude (R·(ã + ½·dt·ω̃ × ã)), position
        takes the constant-acceleration step, attitude the exact rotation of ω̃·dt.
        """
        gx, gy, gz = np.asarray(gyro_frd_rps, dtype=float).tolist()
        fx, fy, fz = np.asarray(accel_frd_mps2, dtype=float).tolist()
        bgx, bgy, bgz = self.gyro_bias_rps.tolist()
        bax, bay, baz = self.accel_bias_mps2.tolist()
        wx, wy, wz = gx - bgx, gy - bgy, gz - bgz
        ax, ay, az = fx - bax, fy - bay, fz - baz
        h = 0.5 * dt_s
        ax, ay, az = ax + h * (wy * az - wz * ay), ay + h * (wz * ax - wx * az), az + h * (wx * ay - wy * ax)

        qw, qx, qy, qz = self.quat_wxyz.tolist()
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
        r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
        r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        rot = self.rot
        rot[0, 0], rot[0, 1], rot[0, 2] = r00, r01, r02
        rot[1, 0], rot[1, 1], rot[1, 2] = r10, r11, r12
        rot[2, 0], rot[2, 1], rot[2, 2] = r20, r21, r22
        fn = r00 * ax + r01 * ay + r02 * az
        fe = r10 * ax + r11 * ay + r12 * az
        fd = r20 * ax + r21 * ay + r22 * az
        f = self.specific_force_ned_mps2
        f[0], f[1], f[2] = fn, fe, fd
        an, ae, ad = fn, fe, fd + GRAVITY_MPS2
        acc = self.accel_ned_mps2
        acc[0], acc[1], acc[2] = an, ae, ad
        rates = self.rates_frd_rps
        rates[0], rates[1], rates[2] = wx, wy, wz

        p, v = self.pos_ned_m, self.vel_ned_mps
        pn, pe, pd = p.tolist()
        vn, ve, vd = v.tolist()
        hdt2 = h * dt_s
        p[0] = pn + (vn * dt_s + an * hdt2)
        p[1] = pe + (ve * dt_s + ae * hdt2)
        p[2] = pd + (vd * dt_s + ad * hdt2)
        v[0], v[1], v[2] = vn + an * dt_s, ve + ae * dt_s, vd + ad * dt_s

        rate = math.sqrt(wx * wx + wy * wy + wz * wz)
        half_angle = 0.5 * rate * dt_s
        s = math.sin(half_angle) / rate if rate > 1e-12 else h
        dw, dx, dy, dz = math.cos(half_angle), s * wx, s * wy, s * wz
        nw = qw * dw - qx * dx - qy * dy - qz * dz
        nx = qw * dx + qx * dw + qy * dz - qz * dy
        ny = qw * dy - qx * dz + qy * dw + qz * dx
        nz = qw * dz + qx * dy - qy * dx + qz * dw
        norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        q = self.quat_wxyz
        q[0], q[1], q[2], q[3] = nw / norm, nx / norm, ny / norm, nz / norm

    def inject(self, dx: np.ndarray) -> None:
        """Add an estimated error state to the nominal state (attitude: q ← Exp(δθ) ⊗ q)."""
        self.pos_ned_m += dx[POS]
        self.vel_ned_mps += dx[VEL]
        self.gyro_bias_rps += dx[GYRO_BIAS]
        self.accel_bias_mps2 += dx[ACCEL_BIAS]
        self.baro_offset_m += float(dx[BARO_OFFSET])
        tx, ty, tz = dx[ATT].tolist()
        angle = math.sqrt(tx * tx + ty * ty + tz * tz)
        s = math.sin(0.5 * angle) / angle if angle > 1e-12 else 0.5
        dw, ex, ey, ez = math.cos(0.5 * angle), s * tx, s * ty, s * tz
        qw, qx, qy, qz = self.quat_wxyz.tolist()
        nw = dw * qw - ex * qx - ey * qy - ez * qz
        nx = dw * qx + ex * qw + ey * qz - ez * qy
        ny = dw * qy - ex * qz + ey * qw + ez * qx
        nz = dw * qz + ex * qy - ey * qx + ez * qw
        norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        q = self.quat_wxyz
        q[0], q[1], q[2], q[3] = nw / norm, nx / norm, ny / norm, nz / norm


class ImuInterval:
    """IMU steps not yet taken into the covariance (as PX4's EKF2 predicts it on accumulated IMU data).

    Sums what the transition over the whole interval needs: its length T (s), the NED velocity
    increment of the specific force ΔV = Σ R·ã·dt (m/s) and Σ R·dt (s).
    """

    def __init__(self) -> None:
        self.dt_s = 0.0
        self.dv_ned_mps = [0.0, 0.0, 0.0]
        self.rot_dt_s = np.zeros((3, 3))
        self._scratch = np.zeros((3, 3))

    def add(self, nominal: NominalState, dt_s: float) -> None:
        """Take in the step the nominal state was just propagated by (``dt_s`` seconds)."""
        self.dt_s += dt_s
        sn, se, sd = nominal.specific_force_ned_mps2.tolist()
        dv = self.dv_ned_mps
        dv[0] += sn * dt_s
        dv[1] += se * dt_s
        dv[2] += sd * dt_s
        np.multiply(nominal.rot, dt_s, out=self._scratch)
        self.rot_dt_s += self._scratch

    def clear(self) -> None:
        """Start a new interval."""
        self.dt_s = 0.0
        self.dv_ned_mps[:] = (0.0, 0.0, 0.0)
        self.rot_dt_s[:] = 0.0

    def write_transition(self, f_mat: np.ndarray) -> None:
        """Write the error-state transition over the interval into ``f_mat`` in place: F = I + A·T plus
        the second-order terms of A²T²/2 — in the position rows ½·T·(velocity row) (δp = ∫δv), and
        velocity ← gyro bias ½·[ΔV]×·ΣR·dt (a gyro bias tilts, the tilt turns the specific force).
        Q stays the sum of the per-step noise (no within-interval position noise or cross terms).

        Only the blocks that change are written; the rest of ``f_mat`` must hold the identity.
        """
        t = self.dt_s
        half_t = 0.5 * t
        f_mat[0, 3] = f_mat[1, 4] = f_mat[2, 5] = t
        fn, fe, fd = self.dv_ned_mps
        # −[ΔV]× into velocity, −½T·[ΔV]× into position
        f_mat[3, 7], f_mat[3, 8] = fd, -fe
        f_mat[4, 6], f_mat[4, 8] = -fd, fn
        f_mat[5, 6], f_mat[5, 7] = fe, -fn
        f_mat[0, 7], f_mat[0, 8] = half_t * fd, -half_t * fe
        f_mat[1, 6], f_mat[1, 8] = -half_t * fd, half_t * fn
        f_mat[2, 6], f_mat[2, 7] = half_t * fe, -half_t * fn
        np.negative(self.rot_dt_s, out=f_mat[VEL, ACCEL_BIAS])
        np.negative(self.rot_dt_s, out=f_mat[ATT, GYRO_BIAS])
        np.multiply(self.rot_dt_s, -half_t, out=f_mat[POS, ACCEL_BIAS])
        np.matmul(skew(self.dv_ned_mps), self.rot_dt_s, out=f_mat[VEL, GYRO_BIAS])
        f_mat[VEL, GYRO_BIAS] *= 0.5


def process_noise(config: EkfConfig, dt_s: float) -> np.ndarray:
    """Discrete process noise Q (16×16, diagonal) for one IMU interval of ``dt_s`` seconds.

    IMU white noise is specified per sample at ``imu_rate_hz``, i.e. a density σ²/rate, so a step
    of dt adds σ²·dt/rate to velocity (attitude); random walks add σ_rw²·dt.
    """
    per_sample_s = 1.0 / config.imu_rate_hz
    q = np.zeros(N_ERROR)
    q[VEL] = config.accel_noise_mps2**2 * per_sample_s * dt_s
    q[ATT] = config.gyro_noise_rps**2 * per_sample_s * dt_s
    q[GYRO_BIAS] = config.gyro_bias_rw**2 * dt_s
    q[ACCEL_BIAS] = config.accel_bias_rw**2 * dt_s
    q[BARO_OFFSET] = config.baro_offset_rw**2 * dt_s
    return np.diag(q)
