"""Vehicle health as the commander sees it, and the pre-arm checks on it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VehicleHealth:
    """Health flags the wiring fills at each commander update.

    ``gcs_link_ok`` is false once the ground station's heartbeat has timed out, and
    ``offboard_signal_ok`` while no offboard setpoint arrived for COM_OF_LOSS_T (both wall clock: the
    links are real time); the others come from the estimator and the sensor drivers.
    """

    ekf_healthy: bool
    gps_fix_ok: bool
    sensors_present: bool
    gcs_link_ok: bool
    offboard_signal_ok: bool = False


def prearm_failures(health: VehicleHealth, home_set: bool) -> list[str]:
    """Why arming is not allowed now, one readable reason per failing check (empty: arming allowed)."""
    reasons = []
    if not health.sensors_present:
        reasons.append("sensors missing")
    if not health.gps_fix_ok:
        reasons.append("no 3D GPS fix")
    if not health.ekf_healthy:
        reasons.append("EKF not healthy")
    if not home_set:
        reasons.append("home position not set")
    return reasons
