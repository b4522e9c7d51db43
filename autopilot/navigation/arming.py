"""Arming: vehicle health as the commander sees it, the pre-arm checks on it, and the automatic disarm.

All pure: the commander feeds them and acts on their answers (it arms and disarms).
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.navigation.battery import BatteryWarning


@dataclass(frozen=True)
class VehicleHealth:
    """Health flags the wiring fills at each commander update.

    ``gcs_link_ok`` is false once the ground station's heartbeat has timed out, and
    ``offboard_signal_ok`` while no offboard setpoint arrived for COM_OF_LOSS_T (both wall clock: the
    links are real time); the others come from the estimator and the sensor drivers.
    ``battery_remaining_frac`` is the pack monitor's charge left (0 … 1; None: no battery reports).
    """

    ekf_healthy: bool
    gps_fix_ok: bool
    sensors_present: bool
    gcs_link_ok: bool
    offboard_signal_ok: bool = False
    battery_remaining_frac: float | None = None


def prearm_failures(
    health: VehicleHealth,
    home_set: bool,
    battery: BatteryWarning = BatteryWarning.NONE,
    fence_violation: str | None = None,
) -> list[str]:
    """Why arming is not allowed now, one readable reason per failing check (empty: arming allowed).

    A battery at its critical level or below refuses arming (PX4); a low one only warns in flight.
    ``fence_violation`` is what of the geofence the vehicle breaches where it stands (None: inside).
    """
    reasons = []
    if not health.sensors_present:
        reasons.append("sensors missing")
    if not health.gps_fix_ok:
        reasons.append("no 3D GPS fix")
    if not health.ekf_healthy:
        reasons.append("EKF not healthy")
    if not home_set:
        reasons.append("home position not set")
    if battery >= BatteryWarning.CRITICAL:
        reasons.append(f"battery {battery.name.lower()}")
    if fence_violation is not None:
        reasons.append(f"outside the geofence ({fence_violation})")
    return reasons


class AutoDisarm:
    """When to disarm by itself, as PX4: COM_DISARM_LAND after a landing, COM_DISARM_PRFLT when the
    vehicle has not flown since arming; each counted from when the vehicle stands idle on the ground
    (simulated time, s).
    """

    def __init__(self) -> None:
        self._has_flown = False
        self._idle_since_s: float | None = None

    def armed(self) -> None:
        """The vehicle armed: nothing flown yet, not idle yet."""
        self._has_flown = False
        self._idle_since_s = None

    def lifted_off(self) -> None:
        """The land detector saw the vehicle leave the ground since arming."""
        self._has_flown = True

    def update(
        self, t_s: float, idle_on_ground: bool, disarm_land_s: float, disarm_preflight_s: float
    ) -> str | None:
        """At ``t_s`` (s): why to disarm now ("landed", "no takeoff"), or None.

        ``idle_on_ground``: landed, not launching and no launch pending; the delays are COM_DISARM_LAND
        and COM_DISARM_PRFLT (s; negative: never).
        """
        if not idle_on_ground:
            self._idle_since_s = None
            return None
        if self._idle_since_s is None:
            self._idle_since_s = t_s
        delay_s = disarm_land_s if self._has_flown else disarm_preflight_s
        if delay_s >= 0.0 and t_s - self._idle_since_s >= delay_s:
            return "landed" if self._has_flown else "no takeoff"
        return None
