"""The navigation's parameters: reference limits, mission and return settings, failsafes, land detector,
and the configs of the safety checks (:class:`SafetyConfig`), each declared next to its check.

Names follow PX4 where PX4 has the setting. ``CTRL_TYPE`` and ``NAV_ACC_RAD`` are fixed by the
interface contract; CTRL_TYPE's values, default and description come from :mod:`flightkit.controllers`.
The parameter server publishes ``specs_of`` each class in :data:`CONFIG_CLASSES`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum

from autopilot.navigation.battery import BatteryConfig
from autopilot.navigation.failure_detector import FailureDetectorConfig
from autopilot.navigation.geofence import GeofenceConfig
from autopilot.navigation.reference import MotionLimits
from autopilot.paramspec import config_from_values, param
from flightkit.controllers import CONTROLLERS, DEFAULT_CONTROLLER, controller_info, ctrl_type_description


class DataLinkLossAction(IntEnum):
    """Values of NAV_DLL_ACT (PX4's numbering)."""

    DISABLED = 0
    HOLD = 1
    RETURN = 2
    LAND = 3


@dataclass
class NavigationConfig:
    """Reference limits, takeoff / mission / return / landing settings, failsafe action, controller choice."""

    takeoff_alt_m: float = param("MIS_TAKEOFF_ALT", 5.0, 0.5, 100.0, "m", "Takeoff height above home")
    launch_grid_s: float = param(
        "MIS_LAUNCH_GRID", 0.0, 0.0, 10.0, "s",
        "A mission started on the ground climbs at the next multiple of this vehicle time (0: at once)",
    )
    mode_grid_s: float = param(
        "COM_MODE_GRID", 0.0, 0.0, 10.0, "s",
        "A mode change commanded in the air takes effect at the next multiple of this vehicle time "
        "(0: at once)",
    )
    cruise_speed_mps: float = param(
        "MPC_XY_CRUISE", 2.0, 0.2, 12.0, "m/s", "Horizontal cruise speed of auto legs"
    )
    acc_xy_mps2: float = param(
        "MPC_ACC_HOR", 2.0, 0.5, 8.0, "m/s^2", "Horizontal acceleration limit of auto legs"
    )
    jerk_xy_mps3: float = param(
        "MPC_JERK_AUTO", 4.0, 0.5, 80.0, "m/s^3", "Horizontal jerk limit of auto legs"
    )
    speed_up_mps: float = param(
        "MPC_Z_V_AUTO_UP", 3.0, 0.5, 8.0, "m/s", "Climb speed of auto legs and takeoff"
    )
    speed_down_mps: float = param("MPC_Z_V_AUTO_DN", 1.5, 0.3, 4.0, "m/s", "Descent speed of auto legs")
    acc_up_mps2: float = param(
        "MPC_ACC_UP_MAX", 4.0, 0.5, 8.0, "m/s^2", "Vertical acceleration limit, climbing"
    )
    acc_down_mps2: float = param(
        "MPC_ACC_DOWN_MAX", 3.0, 0.5, 8.0, "m/s^2", "Vertical acceleration limit, descending"
    )
    jerk_z_mps3: float = param("MPC_JERK_VERT", 20.0, 1.0, 100.0, "m/s^3", "Vertical jerk limit of auto legs")
    land_speed_mps: float = param("MPC_LAND_SPEED", 0.7, 0.2, 3.0, "m/s", "Descent speed near the ground")
    land_slow_height_m: float = param(
        "MPC_LAND_ALT2",
        2.0,
        0.0,
        100.0,
        "m",
        "Height above home below which landing descends at MPC_LAND_SPEED",
    )
    return_alt_m: float = param(
        "RTL_RETURN_ALT", 10.0, 0.0, 500.0, "m", "Return height above home (or the current height if higher)"
    )
    disarm_land_s: float = param(
        "COM_DISARM_LAND", 2.0, -1.0, 20.0, "s", "Delay from landing detected to disarm; negative disables"
    )
    disarm_preflight_s: float = param(
        "COM_DISARM_PRFLT",
        10.0,
        -1.0,
        20.0,
        "s",
        "Delay from arming to disarm when the vehicle does not take off; negative disables",
    )
    acceptance_radius_m: float = param(
        "NAV_ACC_RAD",
        0.5,
        0.05,
        100.0,
        "m",
        "Default horizontal waypoint acceptance radius (item param2 overrides)",
    )
    acceptance_alt_m: float = param(
        "NAV_MC_ALT_RAD", 0.8, 0.05, 10.0, "m", "Vertical waypoint acceptance radius"
    )
    datalink_loss_action: int = param(
        "NAV_DLL_ACT",
        DataLinkLossAction.RETURN.value,
        0,
        3,
        "",
        "GCS link loss in flight: 0 none, 1 hold, 2 return, 3 land",
        is_int=True,
    )
    controller_type: int = param(
        "CTRL_TYPE",
        controller_info(DEFAULT_CONTROLLER).ctrl_type,
        0,
        len(CONTROLLERS) - 1,
        "",
        ctrl_type_description(),
        is_int=True,
    )

    def limits(self, cruise_speed_mps: float | None = None) -> MotionLimits:
        """The reference limits, with ``cruise_speed_mps`` in place of MPC_XY_CRUISE when given."""
        return MotionLimits(
            speed_xy_mps=self.cruise_speed_mps if cruise_speed_mps is None else cruise_speed_mps,
            speed_up_mps=self.speed_up_mps,
            speed_down_mps=self.speed_down_mps,
            acc_xy_mps2=self.acc_xy_mps2,
            acc_up_mps2=self.acc_up_mps2,
            acc_down_mps2=self.acc_down_mps2,
            jerk_xy_mps3=self.jerk_xy_mps3,
            jerk_z_mps3=self.jerk_z_mps3,
        )


@dataclass
class LandDetectorConfig:
    """Thresholds of the land detector (PX4's LNDMC_* where they exist)."""

    z_vel_max_mps: float = param(
        "LNDMC_Z_VEL_MAX", 0.3, 0.05, 2.0, "m/s", "Vertical speed below which the vehicle may be landed"
    )
    xy_vel_max_mps: float = param(
        "LNDMC_XY_VEL_MAX", 1.0, 0.1, 5.0, "m/s", "Horizontal speed below which the vehicle may be landed"
    )
    low_thrust_frac: float = param(
        "LNDMC_THR_FRAC",
        0.3,
        0.05,
        0.9,
        "",
        "Thrust fraction of maximum below which the vehicle may be landed",
    )
    height_max_m: float = param(
        "LNDMC_HGT_MAX", 3.0, 0.5, 100.0, "m", "Height above home above which no landing is detected"
    )
    trigger_time_s: float = param(
        "LNDMC_TRIG_TIME", 1.0, 0.1, 10.0, "s", "Time maybe-landed must hold to declare landed"
    )


SAFETY_CONFIG_CLASSES: tuple[type, ...] = (BatteryConfig, GeofenceConfig, FailureDetectorConfig)
"""The config classes of the safety checks, in :class:`SafetyConfig`'s field order."""


@dataclass(frozen=True)
class SafetyConfig:
    """What the commander's safety checks read besides :class:`NavigationConfig`: the battery's
    thresholds and action (:mod:`.battery`), the geofence's action and limits (:mod:`.geofence`),
    the attitude failure detector's limits (:mod:`.failure_detector`)."""

    battery: BatteryConfig = field(default_factory=BatteryConfig)
    geofence: GeofenceConfig = field(default_factory=GeofenceConfig)
    failure_detector: FailureDetectorConfig = field(default_factory=FailureDetectorConfig)

    @classmethod
    def from_values(cls, values: Mapping[str, float]) -> SafetyConfig:
        """The configs of the parameter values ``values`` (by name; missing ones take their defaults)."""
        return cls(*(config_from_values(c, values) for c in SAFETY_CONFIG_CLASSES))


CONFIG_CLASSES: tuple[type, ...] = (NavigationConfig, LandDetectorConfig, *SAFETY_CONFIG_CLASSES)
"""Every config class of the navigation, for the parameter server."""
