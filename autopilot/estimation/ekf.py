"""The navigation filter: an error-state EKF on filterpy, driven by the IMU, aided by GPS, baro and mag.

filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter` holds the error state δx (16, see
:mod:`.errorstate`) and its covariance and does the covariance predict (F P Fᵀ + Q) and the Joseph-form
update. The nominal state lives in :class:`.errorstate.NominalState` and is propagated by strapdown
integration at every IMU sample; the covariance, as in PX4's EKF2, over accumulated IMU intervals of
``COVARIANCE_PERIOD_S``, and always up to the present before a fusion. δx is zero between updates:
every update's δx is injected into the nominal state and reset to zero at once, so predicting δx is
a no-op, and each update is handed the innovation formed against the nominal state (the prediction
of a zero δx is zero). All of a frame's samples that pass their gates go into one update
(:meth:`NavigationEkf.fuse`): with independent noise this is the sequential updates' result,
linearised once. What the vehicle flies on, :meth:`NavigationEkf.state`, takes each update's
position and velocity correction in gradually (:mod:`.output_predictor`, as PX4's EKF2); resets reach
it at once.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from autopilot.estimation.alignment import GroundAligner
from autopilot.estimation.config import EkfConfig, HeightReference
from autopilot.estimation.errorstate import (
    ACCEL_BIAS,
    ATT,
    BARO_OFFSET,
    GYRO_BIAS,
    N_ERROR,
    POS,
    VEL,
    ImuInterval,
    NominalState,
    process_noise,
)
from autopilot.estimation.health import (
    EkfHealth,
    EkfValidity,
    SensorChannel,
    innovation_test_ratio,
)
from autopilot.estimation.measurements import heading_innovation, heading_jacobian
from autopilot.estimation.output_predictor import OutputPredictor
from autopilot.topics import BaroSample, EstimatedState, GpsSample, ImuSample, MagSample
from flightkit.frames import quat_to_rotmat, skew
from flightkit.simclock import USEC_PER_S

UNAIDED_POS_STD_M = 10.0
"""Position uncertainty from alignment until the first GPS fix resets it."""
UNAIDED_VEL_STD_MPS = 0.5
"""Velocity uncertainty from alignment (at rest) until the first GPS fix resets it."""

COVARIANCE_PERIOD_S = 0.02
"""The covariance is predicted once this much IMU time has accumulated (and before every fusion)."""

_ATT_ACCEL_BIAS = np.r_[ATT, ACCEL_BIAS]
_EYE3 = np.eye(3)
_GPS_ROWS = range(0, 6)  # rows of the stacked measurement: GPS position, GPS velocity, baro, mag
_HORIZONTAL = slice(0, 2)
_BARO_ROW = 6
_MAG_ROW = 7
_N_ROWS = 8


class FusionResult(NamedTuple):
    """Which of one :meth:`NavigationEkf.fuse` call's samples were used (False for a sample not given)."""

    gps: bool  # position and velocity both used (fused or taken as a reset)
    baro: bool
    mag: bool


class _ErrorStateFilter(ExtendedKalmanFilter):
    """filterpy's EKF whose state is the error state."""

    def predict_x(self, u: object = 0) -> None:
        """δx is zero between updates; the nominal state carries the motion."""


def _given(_dx: np.ndarray, value: np.ndarray) -> np.ndarray:
    """filterpy callback returning a precomputed Jacobian or prediction."""
    return value


def _finite(*values: np.ndarray) -> bool:
    """True if every element is finite (a sum is non-finite if any term is inf or NaN)."""
    total = 0.0
    for v in values:
        total += sum(v.tolist()) if v.ndim == 1 else v.sum()  # on a few elements Python's sum is cheaper
    return math.isfinite(total)


class NavigationEkf:
    """Position, velocity, attitude and IMU biases from IMU, GPS, barometer and magnetometer.

    Call :meth:`predict` with every IMU sample and :meth:`fuse` with the other sensors' samples that
    arrived with it (same simulated clock); ``fuse_gps``, ``fuse_baro`` and ``fuse_mag`` fuse one
    each. The filter first aligns on the ground (the vehicle at rest for ``EKF_ALIGN_T``), then
    resets position and velocity to the first 3D GPS fix. ``EKF_HGT_REF`` chooses the height
    reference: with the barometer (the default) the height starts at 0 where the filter aligned and
    follows the barometer, GPS altitude is not fused and resets keep the height (the first fix and a
    GPS reset set the horizontal position only); with GPS, GPS altitude is fused into the height
    like the horizontal position, and the barometer's offset is estimated against it.
    ``config`` is read at construction: changed parameters take effect in a new filter.
    """

    def __init__(self, config: EkfConfig | None = None) -> None:
        self.config = config if config is not None else EkfConfig()
        cfg = self.config
        self._baro_height = cfg.height_ref == HeightReference.BARO
        self._gps_pos_rows = (0, 1) if self._baro_height else (0, 1, 2)
        self._kf = _ErrorStateFilter(dim_x=N_ERROR, dim_z=6)
        self._kf.x = np.zeros(N_ERROR)
        self._kf.F = np.eye(N_ERROR)
        self._nominal = NominalState()
        self._output = OutputPredictor(cfg.tau_pos_s, cfg.tau_vel_s)
        self._aligner = GroundAligner(cfg)
        self._aligned = False
        self._gps_initialised = False
        self._baro_offset_initialised = False
        self._last_imu_us: int | None = None
        self._now_us = 0
        self._interval = ImuInterval()  # IMU steps not yet in the covariance
        self._q_per_s = process_noise(cfg, 1.0)
        self._kf.Q = np.zeros((N_ERROR, N_ERROR))

        self._gps_pos = SensorChannel()
        self._gps_vel = SensorChannel()
        self._baro = SensorChannel()
        self._mag = SensorChannel()
        self._channels = (self._gps_pos, self._gps_vel, self._baro, self._mag)
        self._imu_samples = 0
        self._imu_rejected = 0
        self._imu_gaps = 0
        self._pos_resets = 0
        self._vel_resets = 0
        self._validity_now: tuple[EkfValidity, tuple[bool | int, ...]] | None = None  # (snapshot, its fields)

        self._gps_var = np.array(
            [cfg.gps_pos_noise_m**2] * 2 + [cfg.gps_alt_noise_m**2] + [cfg.gps_vel_noise_mps**2] * 3
        )
        self._gps_gates = (cfg.gps_pos_gate_sd,) * 3 + (cfg.gps_vel_gate_sd,) * 3
        self._baro_var = cfg.baro_noise_m**2
        self._mag_h_att = heading_jacobian(cfg.mag_declination_deg, cfg.mag_inclination_deg)
        # the stacked measurement of one frame: Jacobian rows, innovations, variances; a fusion uses
        # the rows listed in _rows
        self._h_all = np.zeros((_N_ROWS, N_ERROR))
        self._h_all[_GPS_ROWS, 0:6] = np.eye(6)
        self._h_all[_BARO_ROW, 2] = -1.0  # height = −z
        self._h_all[_BARO_ROW, BARO_OFFSET] = 1.0
        self._h_all[_MAG_ROW, ATT] = self._mag_h_att
        self._innov_all = np.zeros(_N_ROWS)
        self._var_all = np.zeros(_N_ROWS)
        self._var_all[_GPS_ROWS] = self._gps_var
        self._var_all[_BARO_ROW] = self._baro_var
        self._rows: list[int] = []
        self._h_of_rows: dict[tuple[int, ...], np.ndarray] = {}
        self._zeros = np.zeros(_N_ROWS)

    # ----------------------------------------------------------------------------------------------
    # inputs

    def predict(self, imu: ImuSample) -> None:
        """Propagate to ``imu.time_us`` with this sample (dt from the previous sample's stamp)."""
        if not _finite(imu.accel_frd_mps2, imu.gyro_frd_rps):
            self._imu_rejected += 1
            return
        t = imu.time_us
        if self._last_imu_us is None:
            dt_s = 0.0
        else:
            dt_us = t - self._last_imu_us
            if dt_us <= 0:
                self._imu_rejected += 1
                return
            dt_s = dt_us / USEC_PER_S
            if dt_s > self.config.imu_max_dt_s:
                dt_s = self.config.imu_max_dt_s
                self._imu_gaps += 1
        self._last_imu_us = t
        self._now_us = max(self._now_us, t)
        self._imu_samples += 1
        if not self._aligned:
            self._aligner.add_imu(imu, dt_s)
            self._try_align()
            return
        nominal = self._nominal
        nominal.propagate(imu.gyro_frd_rps, imu.accel_frd_mps2, dt_s)
        self._output.advance(dt_s)
        interval = self._interval
        interval.add(nominal, dt_s)
        if interval.dt_s >= COVARIANCE_PERIOD_S * (1.0 - 1e-9):
            self._predict_covariance()

    def fuse(
        self, gps: GpsSample | None = None, baro: BaroSample | None = None, mag: MagSample | None = None
    ) -> FusionResult:
        """Fuse the samples that arrived with the last IMU sample in one filter update.

        Each is gated against the state and covariance before the update, as :meth:`fuse_gps`,
        :meth:`fuse_baro` and :meth:`fuse_mag` describe; the rows that pass are fused together.
        """
        if self._interval.dt_s > 0.0 and (gps is not None or baro is not None or mag is not None):
            self._predict_covariance()
        rows = self._rows
        rows.clear()
        gps_ok = gps is not None and self._gate_gps(gps)
        baro_ok = baro is not None and self._gate_baro(baro)
        mag_ok = mag is not None and self._gate_mag(mag)
        if rows:
            self._fuse_rows()
        return FusionResult(gps_ok, baro_ok, mag_ok)

    def fuse_gps(self, gps: GpsSample) -> bool:
        """Fuse a GPS fix (NED position and velocity); True if all of it passed its gates and was used.

        Position and velocity are gated separately and the part that passes is fused. The first fix
        after alignment resets position and velocity; a part rejected while it has not been fused
        for ``EKF_NOAID_TOUT`` resets its states to the fix.
        """
        return self.fuse(gps=gps).gps

    def fuse_baro(self, baro: BaroSample) -> bool:
        """Fuse a barometric altitude (AMSL) as height plus the estimated baro offset; True if fused.

        The first sample after a height reset (alignment, GPS reset) re-references the offset to the
        current height and is not fused.
        """
        return self.fuse(baro=baro).baro

    def fuse_mag(self, mag: MagSample) -> bool:
        """Fuse the tilt-compensated magnetic heading; True if fused (see :mod:`.measurements`)."""
        return self.fuse(mag=mag).mag

    def _gate_gps(self, gps: GpsSample) -> bool:
        """Gate a fix (or reset to it) and list the rows that passed; True if all of it was used."""
        t = gps.time_us
        self._now_us = max(self._now_us, t)
        if gps.fix_type < 3 or not _finite(gps.pos_ned_m, gps.vel_ned_mps):
            return False
        self._gps_pos.receive(t)
        self._gps_vel.receive(t)
        if not self._aligned:
            return False
        if not self._gps_initialised:
            self._reset_position(gps)
            self._reset_velocity(gps)
            self._gps_initialised = True
            return True
        cfg = self.config
        nom = self._nominal
        p_mat = self._kf.P
        var = self._gps_var
        innov = self._innov_all
        innov[0:3] = gps.pos_ned_m
        innov[0:3] -= nom.pos_ned_m
        innov[3:6] = gps.vel_ned_mps
        innov[3:6] -= nom.vel_ned_mps
        gates = self._gps_gates
        ratios = [innovation_test_ratio(innov[i], p_mat[i, i] + var[i], gates[i]) for i in _GPS_ROWS]
        pos_ok = self._gps_pos.record(t, max(ratios[i] for i in self._gps_pos_rows))
        vel_ok = self._gps_vel.record(t, max(ratios[3:6]))
        if pos_ok:
            self._rows.extend(self._gps_pos_rows)
        elif self._gps_pos.since_fused_s(t) > cfg.no_aid_timeout_s:
            self._reset_position(gps)
            pos_ok = True
        if vel_ok:
            self._rows.extend((3, 4, 5))
        elif self._gps_vel.since_fused_s(t) > cfg.no_aid_timeout_s:
            self._reset_velocity(gps)
            vel_ok = True
        return pos_ok and vel_ok

    def _gate_baro(self, baro: BaroSample) -> bool:
        """Gate a baro sample (or re-reference the offset) and list its row if it passed."""
        t = baro.time_us
        self._now_us = max(self._now_us, t)
        alt_m = float(baro.pressure_alt_m)
        if not math.isfinite(alt_m):
            return False
        self._baro.receive(t)
        if not self._aligned:
            return False
        nom = self._nominal
        p_mat = self._kf.P
        var = self._baro_var
        if not self._baro_offset_initialised:
            # o = alt + z  ⇒  δo = δz − n: the offset inherits the height's covariance plus the noise
            nom.baro_offset_m = alt_m + float(nom.pos_ned_m[2])
            p_mat[BARO_OFFSET, :] = p_mat[2, :]
            p_mat[:, BARO_OFFSET] = p_mat[:, 2]
            p_mat[BARO_OFFSET, BARO_OFFSET] = p_mat[2, 2] + var
            self._baro_offset_initialised = True
            return False
        innov = alt_m - (nom.baro_offset_m - float(nom.pos_ned_m[2]))
        s = p_mat[2, 2] + p_mat[BARO_OFFSET, BARO_OFFSET] - 2.0 * p_mat[2, BARO_OFFSET] + var
        if not self._baro.record(t, innovation_test_ratio(innov, s, self.config.baro_gate_sd)):
            return False
        self._innov_all[_BARO_ROW] = innov
        self._rows.append(_BARO_ROW)
        return True

    def _gate_mag(self, mag: MagSample) -> bool:
        """Gate a mag heading (or feed the alignment) and list its row if it passed."""
        t = mag.time_us
        self._now_us = max(self._now_us, t)
        if not _finite(mag.field_frd_gauss):
            return False
        self._mag.receive(t)
        if not self._aligned:
            self._aligner.add_mag(mag)
            self._try_align()
            return False
        cfg = self.config
        hi = heading_innovation(
            quat_to_rotmat(self._nominal.quat_wxyz),
            mag.field_frd_gauss,
            cfg.mag_declination_deg,
            cfg.mag_inclination_deg,
            cfg.mag_noise_gauss,
        )
        if hi is None:
            return False
        p_att = self._kf.P[ATT, ATT]
        s = float(hi.h_att @ p_att @ hi.h_att) + hi.var_rad2
        if not self._mag.record(t, innovation_test_ratio(hi.innovation_rad, s, cfg.heading_gate_sd)):
            return False
        self._innov_all[_MAG_ROW] = hi.innovation_rad
        self._var_all[_MAG_ROW] = hi.var_rad2
        self._rows.append(_MAG_ROW)
        return True

    # ----------------------------------------------------------------------------------------------
    # outputs

    def state(self) -> EstimatedState:
        """The published estimate (new arrays): the filter's state with position and velocity through the
        output predictor (EKF_TAU_POS / EKF_TAU_VEL); ``valid`` when aligned and healthy."""
        nom = self._nominal
        out = self._output
        return EstimatedState(
            time_us=self._last_imu_us if self._last_imu_us is not None else 0,
            pos_ned_m=nom.pos_ned_m + out.pos_offset_m,
            vel_ned_mps=nom.vel_ned_mps + out.vel_offset_mps,
            quat_wxyz=nom.quat_wxyz.copy(),
            rates_frd_rps=nom.rates_frd_rps.copy(),
            accel_ned_mps2=nom.accel_ned_mps2.copy(),
            valid=self._aligned and self.healthy,
        )

    @property
    def healthy(self) -> bool:
        """``health.healthy`` (valid, nothing timed out, no test persistently failing), cheaply."""
        return self._validity()[4]

    @property
    def health(self) -> EkfHealth:
        """Validity flags, sensor timeouts, persistent innovation failures and counters, now."""
        cfg = self.config
        now = self._now_us
        tout, fail = cfg.sensor_timeout_s, cfg.fail_time_s
        imu_timed_out, attitude_valid, position_valid, velocity_valid, healthy = self._validity()
        return EkfHealth(
            aligned=self._aligned,
            attitude_valid=attitude_valid,
            position_valid=position_valid,
            velocity_valid=velocity_valid,
            imu_timed_out=imu_timed_out,
            gps_pos=self._gps_pos.snapshot(now, tout, fail),
            gps_vel=self._gps_vel.snapshot(now, tout, fail),
            baro=self._baro.snapshot(now, tout, fail),
            mag=self._mag.snapshot(now, tout, fail),
            imu_samples=self._imu_samples,
            imu_rejected=self._imu_rejected,
            imu_gaps=self._imu_gaps,
            pos_resets=self._pos_resets,
            vel_resets=self._vel_resets,
            healthy=healthy,
        )

    def validity(self) -> EkfValidity:
        """Validity flags and reset counters now; cheap enough for every frame (the same object while
        nothing changes)."""
        cfg = self.config
        imu_timed_out, attitude_valid, position_valid, velocity_valid, _ = self._validity()
        mag_ok = self._mag.ok(self._now_us, cfg.sensor_timeout_s * USEC_PER_S, cfg.fail_time_s * USEC_PER_S)
        fields = (
            attitude_valid, position_valid, velocity_valid, attitude_valid and mag_ok, not imu_timed_out,
            self._pos_resets, self._vel_resets,
        )
        if self._validity_now is None or self._validity_now[1] != fields:
            self._validity_now = (EkfValidity(*fields), fields)  # type: ignore[arg-type]
        return self._validity_now[0]

    def _validity(self) -> tuple[bool, bool, bool, bool, bool]:
        """(imu_timed_out, attitude_valid, position_valid, velocity_valid, healthy) now, as in
        :attr:`health` but without building its snapshots (this runs every frame)."""
        cfg = self.config
        now = self._now_us
        imu_timed_out = self._last_imu_us is None or now - self._last_imu_us > cfg.imu_timeout_s * USEC_PER_S
        nom = self._nominal
        finite = _finite(nom.pos_ned_m, nom.vel_ned_mps, nom.quat_wxyz, self._kf.P)
        attitude_valid = self._aligned and not imu_timed_out and finite
        position_valid = attitude_valid and self._gps_pos.since_fused_s(now) <= cfg.no_aid_timeout_s
        velocity_valid = attitude_valid and self._gps_vel.since_fused_s(now) <= cfg.no_aid_timeout_s
        healthy = attitude_valid and position_valid and velocity_valid
        if healthy:
            tout_us, fail_us = cfg.sensor_timeout_s * USEC_PER_S, cfg.fail_time_s * USEC_PER_S
            for channel in self._channels:
                if not channel.ok(now, tout_us, fail_us):
                    return imu_timed_out, attitude_valid, position_valid, velocity_valid, False
        return imu_timed_out, attitude_valid, position_valid, velocity_valid, healthy

    @property
    def aligned(self) -> bool:
        """True once the ground alignment is done."""
        return self._aligned

    @property
    def covariance(self) -> np.ndarray:
        """A copy of the error-state covariance (16×16, order in :mod:`.errorstate`) at the last IMU
        sample."""
        return self._current_covariance().copy()

    @property
    def covariance_diag(self) -> np.ndarray:
        """The error-state variances (16,), order in :mod:`.errorstate`, at the last IMU sample."""
        return np.diag(self._current_covariance()).copy()

    @property
    def gyro_bias_rps(self) -> np.ndarray:
        """Estimated gyro bias, body FRD (rad/s)."""
        return self._nominal.gyro_bias_rps.copy()

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        """Estimated accelerometer bias, body FRD (m/s²)."""
        return self._nominal.accel_bias_mps2.copy()

    @property
    def baro_offset_m(self) -> float:
        """Estimated barometric altitude (AMSL) minus height above the origin (m)."""
        return self._nominal.baro_offset_m

    # ----------------------------------------------------------------------------------------------
    # internals

    def _try_align(self) -> None:
        alignment = self._aligner.result()
        if alignment is None:
            return
        cfg = self.config
        self._nominal.quat_wxyz[:] = alignment.quat_wxyz
        p_mat = np.zeros((N_ERROR, N_ERROR))
        p_mat[POS, POS] = np.eye(3) * UNAIDED_POS_STD_M**2
        if self._baro_height:  # down = 0 here, where the vehicle stands, defines the frame: no error
            p_mat[2, 2] = 0.0
        p_mat[VEL, VEL] = np.eye(3) * UNAIDED_VEL_STD_MPS**2
        p_mat[np.ix_(_ATT_ACCEL_BIAS, _ATT_ACCEL_BIAS)] = alignment.att_accel_bias_cov
        p_mat[GYRO_BIAS, GYRO_BIAS] = np.eye(3) * cfg.gyro_bias_init_rps**2
        p_mat[BARO_OFFSET, BARO_OFFSET] = UNAIDED_POS_STD_M**2  # re-referenced at the first baro sample
        self._kf.P = p_mat
        self._aligned = True

    def _predict_covariance(self) -> None:
        """Take the IMU steps since the last covariance predict into the covariance."""
        self._predict_interval()
        self._interval.clear()

    def _predict_interval(self) -> None:
        """filterpy's covariance predict F P Fᵀ + Q over the pending IMU interval (Q is linear in T)."""
        kf = self._kf
        interval = self._interval
        interval.write_transition(kf.F)
        np.multiply(self._q_per_s, interval.dt_s, out=kf.Q)
        kf.predict()

    def _current_covariance(self) -> np.ndarray:
        """The covariance predicted up to the last IMU sample, leaving the filter as it is."""
        kf = self._kf
        if self._interval.dt_s == 0.0:
            return kf.P
        p_mat = kf.P
        self._predict_interval()
        current, kf.P = kf.P, p_mat
        return current

    def _fuse_rows(self) -> None:
        """One filterpy update with the listed rows of the stacked measurement (R diagonal)."""
        rows = tuple(self._rows)
        h_mat = self._h_of_rows.get(rows)
        if h_mat is None:
            h_mat = self._h_of_rows[rows] = self._h_all[self._rows]
        self._fuse(self._innov_all[self._rows], h_mat, np.diag(self._var_all[self._rows]))

    def _fuse(self, innovation: np.ndarray, h_mat: np.ndarray, r_mat: np.ndarray) -> None:
        """filterpy update with an innovation, then inject δx and reset it (attitude: reset Jacobian)."""
        kf = self._kf
        zero = self._zeros[: len(innovation)]
        kf.update(innovation, _given, _given, R=r_mat, args=(h_mat,), hx_args=(zero,))
        dx = kf.x
        self._nominal.inject(dx)
        self._output.absorb(dx[POS], dx[VEL])
        g_mat = _EYE3 + skew(0.5 * dx[ATT])  # global attitude error: δθ⁺ ≈ (I + ½[δθ̂]×) δθ − δθ̂
        p_mat = kf.P
        p_mat[ATT, :] = g_mat @ p_mat[ATT, :]
        p_mat[:, ATT] = p_mat[:, ATT] @ g_mat.T
        sym = p_mat + p_mat.T
        sym *= 0.5
        kf.P = sym
        dx[:] = 0.0

    def _reset_position(self, gps: GpsSample) -> None:
        """Position to the fix: horizontally only with the barometer as height reference."""
        if self._baro_height:
            self._nominal.pos_ned_m[_HORIZONTAL] = gps.pos_ned_m[_HORIZONTAL]
            self._reset_block(_HORIZONTAL, self._gps_var[_HORIZONTAL])
        else:
            self._nominal.pos_ned_m[:] = gps.pos_ned_m
            self._reset_block(POS, self._gps_var[0:3])
            self._baro_offset_initialised = False  # the height moved: re-reference the baro
        self._pos_resets += 1
        self._gps_pos.mark_fused(gps.time_us)

    def _reset_velocity(self, gps: GpsSample) -> None:
        self._nominal.vel_ned_mps[:] = gps.vel_ned_mps
        self._reset_block(VEL, self._gps_var[3:6])
        self._vel_resets += 1
        self._gps_vel.mark_fused(gps.time_us)

    def _reset_block(self, block: slice, var: np.ndarray) -> None:
        p_mat = self._kf.P
        p_mat[block, :] = 0.0
        p_mat[:, block] = 0.0
        p_mat[block, block] = np.diag(var)
