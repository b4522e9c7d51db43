"""The local NED frame's origin on the earth, and GPS fixes converted into that frame.

Latitude and longitude of the origin are the mean of the first :data:`ORIGIN_FIXES` 3D fixes and stay
fixed. Its altitude depends on the height reference (``EKF_HGT_REF``):

- GPS: the mean of the same fixes, fixed; the EKF fuses GPS altitude into the height.
- Barometer: the height states follow the barometer and never see GPS altitude; the origin's
  altitude (the AMSL altitude of down = 0) is what GPS says about it: a scalar Kalman filter
  (filterpy) takes each fix's altitude plus the estimated down coordinate at that instant as a
  measurement of it (noise ``EKF_GPS_PV_NOISE``), starting from the mean above and drifting as the
  barometer does (``EKF_BARO_B_NOISE``). So the flight (heights above home) follows the barometer,
  and only the AMSL figures (HOME_POSITION, GLOBAL_POSITION_INT) improve as GPS averages.
"""

from __future__ import annotations

import logging

import numpy as np
from filterpy.kalman import KalmanFilter

from autopilot.estimation.config import EkfConfig, HeightReference
from autopilot.estimation.health import USEC_PER_S, innovation_test_ratio
from autopilot.topics import GnssFix, GpsSample
from flightkit.home import GeodeticPoint

log = logging.getLogger("autopilot.estimation.origin")

ORIGIN_FIXES = 50
"""3D fixes averaged into the origin (5 s at 10 Hz): one fix would put the whole local frame off by
its noise (0.35 m per axis, 0.8 m vertically); the mean of 50 is off by a seventh of that."""


class LocalOrigin:
    """Finds the origin from the first fixes, then converts each fix to NED around it."""

    def __init__(self, config: EkfConfig, fixes: int = ORIGIN_FIXES) -> None:
        self._config = config
        self._fixes_needed = fixes
        self._fixes: list[tuple[float, float, float]] = []
        self._lat_lon: tuple[float, float] | None = None
        self._alt = KalmanFilter(dim_x=1, dim_z=1)
        self._alt.H = np.ones((1, 1))
        self._alt.R = np.full((1, 1), config.gps_alt_noise_m**2)
        self._refined = config.height_ref == HeightReference.BARO
        self._last_fix_us = 0

    @property
    def point(self) -> GeodeticPoint | None:
        """The origin now (None until the first :data:`ORIGIN_FIXES` 3D fixes have come)."""
        if self._lat_lon is None:
            return None
        return GeodeticPoint(*self._lat_lon, float(self._alt.x[0, 0]))

    @property
    def alt_std_m(self) -> float:
        """Standard deviation (m) of the origin's altitude (infinite before it is found)."""
        return float(np.sqrt(self._alt.P[0, 0])) if self._lat_lon is not None else float("inf")

    def on_fix(self, fix: GnssFix, down_m: float) -> GpsSample | None:
        """Take a fix, given the estimated down coordinate (m) at its time; the fix in NED around the
        origin, or None while the origin is still being found (or the fix is not a 3D one)."""
        if fix.fix_type < 3:
            return None
        if self._lat_lon is None:
            self._fixes.append((fix.lat_deg, fix.lon_deg, fix.alt_m))
            if len(self._fixes) < self._fixes_needed:
                return None
            lat, lon, alt = np.mean(self._fixes, axis=0).tolist()
            self._lat_lon = (lat, lon)
            self._alt.x = np.full((1, 1), alt)
            self._alt.P = np.full((1, 1), self._config.gps_alt_noise_m**2 / len(self._fixes))
            log.info("origin at %.7f, %.7f, %.2f m AMSL (mean of %d fixes)", lat, lon, alt, len(self._fixes))
        elif self._refined:
            self._refine(fix, down_m)
        self._last_fix_us = fix.time_us
        point = self.point
        assert point is not None
        return GpsSample(
            time_us=fix.time_us,
            pos_ned_m=point.ned_of(fix.lat_deg, fix.lon_deg, fix.alt_m),
            vel_ned_mps=fix.vel_ned_mps,
            eph_m=fix.eph_m,
            epv_m=fix.epv_m,
            fix_type=fix.fix_type,
            satellites=fix.satellites,
        )

    def _refine(self, fix: GnssFix, down_m: float) -> None:
        """One update of the origin's altitude with ``fix.alt_m + down_m`` (outliers gated out)."""
        cfg, kf = self._config, self._alt
        dt_s = max(fix.time_us - self._last_fix_us, 0) / USEC_PER_S
        kf.Q = np.full((1, 1), cfg.baro_offset_rw**2 * dt_s)
        kf.predict()
        measured_m = fix.alt_m + down_m
        innovation = measured_m - float(kf.x[0, 0])
        if innovation_test_ratio(innovation, float(kf.P[0, 0] + kf.R[0, 0]), cfg.gps_pos_gate_sd) <= 1.0:
            kf.update(np.array([[measured_m]]))
