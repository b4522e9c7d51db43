"""The battery's warning level, as PX4 judges it: charge left against BAT_LOW_THR / BAT_CRIT_THR /
BAT_EMERGEN_THR (pure, no I/O).

The charge comes from the plant's pack monitor (BATTERY_STATUS on the HIL link, a smart battery's
fuel gauge). While armed the level only rises, as in PX4: a reading that climbs back over a
threshold (a noisy or recovering voltage) does not clear a warning in flight. What the failsafe does
at each level is COM_LOW_BAT_ACT (:class:`LowBatteryAction`, :mod:`.failsafe`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from autopilot.paramspec import param


class BatteryWarning(IntEnum):
    """How low the battery is (PX4's battery_status warning)."""

    NONE = 0
    LOW = 1
    CRITICAL = 2
    EMERGENCY = 3

    @property
    def charge_state(self) -> int:
        """BATTERY_STATUS.charge_state (MAV_BATTERY_CHARGE_STATE) of this level."""
        return _CHARGE_STATES[self]


_CHARGE_STATES = {
    BatteryWarning.NONE: mavlink.MAV_BATTERY_CHARGE_STATE_OK,
    BatteryWarning.LOW: mavlink.MAV_BATTERY_CHARGE_STATE_LOW,
    BatteryWarning.CRITICAL: mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL,
    BatteryWarning.EMERGENCY: mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY,
}


class LowBatteryAction(IntEnum):
    """Values of COM_LOW_BAT_ACT (PX4's numbering)."""

    WARN = 0
    """Warn at every level; the flight goes on."""
    RETURN = 1
    """Return at the critical level (and at the emergency level)."""
    LAND = 2
    """Land where the vehicle is at the critical level."""
    RETURN_THEN_LAND = 3
    """Return at the critical level, land at the emergency level."""


@dataclass
class BatteryConfig:
    """The battery failsafe's thresholds and action (PX4's names, defaults and ranges)."""

    low_frac: float = param(
        "BAT_LOW_THR", 0.15, 0.12, 0.5, "", "Charge left (fraction) below which the battery is low: warning"
    )
    critical_frac: float = param(
        "BAT_CRIT_THR", 0.07, 0.05, 0.25, "",
        "Charge left (fraction) below which the battery is critical: COM_LOW_BAT_ACT; arming refused",
    )
    emergency_frac: float = param(
        "BAT_EMERGEN_THR", 0.05, 0.03, 0.1, "",
        "Charge left (fraction) below which the battery is an emergency: COM_LOW_BAT_ACT",
    )
    action: int = param(
        "COM_LOW_BAT_ACT", LowBatteryAction.WARN.value, 0, 3, "",
        "Battery failsafe: 0 warn, 1 return at critical, 2 land at critical, "
        "3 return at critical and land at emergency",
        is_int=True,
    )


def battery_warning(remaining_frac: float, config: BatteryConfig) -> BatteryWarning:
    """The level of ``remaining_frac`` (0 … 1) by the thresholds of ``config``."""
    if remaining_frac < config.emergency_frac:
        return BatteryWarning.EMERGENCY
    if remaining_frac < config.critical_frac:
        return BatteryWarning.CRITICAL
    if remaining_frac < config.low_frac:
        return BatteryWarning.LOW
    return BatteryWarning.NONE


class BatteryMonitor:
    """The warning level over time: rises at once, falls only while disarmed."""

    def __init__(self) -> None:
        self.warning = BatteryWarning.NONE
        self.remaining_frac: float | None = None
        """The newest charge reading (0 … 1); None while no battery reports."""

    def update(self, remaining_frac: float | None, armed: bool, config: BatteryConfig) -> BatteryWarning:
        """The level after the reading ``remaining_frac`` (None: no battery monitored, no warning)."""
        self.remaining_frac = remaining_frac
        if remaining_frac is None:
            self.warning = BatteryWarning.NONE
            return self.warning
        level = battery_warning(remaining_frac, config)
        self.warning = max(self.warning, level) if armed else level
        return self.warning
