"""Per-sensor bookkeeping (arrivals, innovation gates, counters) and the estimator's health snapshot.

Gates follow PX4's EKF2_*_GATE: a test ratio y² / (gate² · S) per axis, where S is the innovation
variance and gate is in standard deviations; an axis group is rejected when its largest ratio
exceeds 1. All times are simulated µs.
"""

from __future__ import annotations

from dataclasses import dataclass

from flightkit.simclock import USEC_PER_S


def innovation_test_ratio(innovation: float, innovation_var: float, gate_sd: float) -> float:
    """PX4's innovation test ratio: > 1 means outside the ``gate_sd``-sigma gate."""
    return innovation * innovation / (gate_sd * gate_sd * innovation_var)


@dataclass(frozen=True)
class ChannelHealth:
    """One fused quantity's status (GPS position, GPS velocity, baro height, mag heading)."""

    timed_out: bool  # no usable sample for longer than the sensor timeout
    failing: bool  # every sample rejected for longer than the failure time
    received: int  # usable samples since start
    fused: int
    rejected: int  # by the innovation gate
    test_ratio: float  # of the newest gated sample (> 1 = rejected); NaN before the first


class SensorChannel:
    """Arrival times, gate outcomes and counters of one fused quantity."""

    def __init__(self) -> None:
        self.received = 0
        self.fused = 0
        self.rejected = 0
        self.test_ratio = float("nan")
        self.last_rx_us: int | None = None
        self.last_fused_us: int | None = None
        self._rejecting_since_us: int | None = None

    def receive(self, time_us: int) -> None:
        """Note a usable sample's arrival."""
        self.received += 1
        self.last_rx_us = time_us

    def record(self, time_us: int, ratio: float) -> bool:
        """Record a gated sample's test ratio; True if it passed (and is to be fused)."""
        self.test_ratio = ratio
        if ratio <= 1.0:
            self.mark_fused(time_us)
            return True
        self.rejected += 1
        if self._rejecting_since_us is None:
            self._rejecting_since_us = time_us
        return False

    def mark_fused(self, time_us: int) -> None:
        """Note that a sample was used (fused, or taken as a reset)."""
        self.fused += 1
        self.last_fused_us = time_us
        self._rejecting_since_us = None

    def since_fused_s(self, now_us: int) -> float:
        """Seconds since the last fusion (infinite before the first)."""
        return float("inf") if self.last_fused_us is None else (now_us - self.last_fused_us) / USEC_PER_S

    def timed_out(self, now_us: int, timeout_s: float) -> bool:
        """True if no usable sample arrived for longer than ``timeout_s`` before ``now_us``."""
        return self._timed_out_us(now_us, timeout_s * USEC_PER_S)

    def failing(self, now_us: int, fail_time_s: float) -> bool:
        """True if every gated sample was rejected for at least ``fail_time_s`` before ``now_us``."""
        return self._failing_us(now_us, fail_time_s * USEC_PER_S)

    def ok(self, now_us: int, timeout_us: float, fail_time_us: float) -> bool:
        """Neither timed out nor failing at ``now_us`` (limits in µs): the per-frame health check."""
        return not self._timed_out_us(now_us, timeout_us) and not self._failing_us(now_us, fail_time_us)

    def _timed_out_us(self, now_us: int, timeout_us: float) -> bool:
        return self.last_rx_us is None or now_us - self.last_rx_us > timeout_us

    def _failing_us(self, now_us: int, fail_time_us: float) -> bool:
        return self._rejecting_since_us is not None and now_us - self._rejecting_since_us >= fail_time_us

    def snapshot(self, now_us: int, timeout_s: float, fail_time_s: float) -> ChannelHealth:
        """The channel's status at ``now_us``."""
        return ChannelHealth(
            self.timed_out(now_us, timeout_s), self.failing(now_us, fail_time_s), self.received, self.fused,
            self.rejected, self.test_ratio,
        )


@dataclass(frozen=True)
class EkfValidity:
    """What the estimate may be used for now, and how often it jumped (the per-frame part of
    :class:`EkfHealth`)."""

    attitude_valid: bool  # aligned, IMU fresh, state finite
    position_valid: bool  # attitude valid and GPS position fused within EKF_NOAID_TOUT
    velocity_valid: bool  # attitude valid and GPS velocity fused within EKF_NOAID_TOUT
    heading_valid: bool  # attitude valid and the magnetometer heading neither timed out nor failing
    imu_ok: bool  # IMU samples arrive (not timed out)
    pos_resets: int  # position reset to GPS (the first fix included)
    vel_resets: int


@dataclass(frozen=True)
class EkfHealth:
    """What arming checks and failsafes read (PX4: estimator_status flags and test ratios)."""

    aligned: bool
    attitude_valid: bool  # aligned, IMU fresh, state finite
    position_valid: bool  # attitude valid and GPS position fused within EKF_NOAID_TOUT
    velocity_valid: bool  # attitude valid and GPS velocity fused within EKF_NOAID_TOUT
    imu_timed_out: bool
    gps_pos: ChannelHealth
    gps_vel: ChannelHealth
    baro: ChannelHealth
    mag: ChannelHealth
    imu_samples: int  # integrated IMU samples (alignment included)
    imu_rejected: int  # non-finite or not newer than the previous sample
    imu_gaps: int  # intervals longer than EKF_IMU_MAX_DT (clamped)
    pos_resets: int  # position reset to GPS (the first fix included)
    vel_resets: int
    healthy: bool  # all of the above good: valid, nothing timed out, no test persistently failing

    @property
    def any_timed_out(self) -> bool:
        """True if the IMU or any aiding sensor timed out."""
        return self.imu_timed_out or any(c.timed_out for c in (self.gps_pos, self.baro, self.mag))

    @property
    def any_failing(self) -> bool:
        """True if any innovation test is persistently failing."""
        return any(c.failing for c in (self.gps_pos, self.gps_vel, self.baro, self.mag))
