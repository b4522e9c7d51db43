"""Navigation: what happens in flight — reference generation and the commander.

- :mod:`~autopilot.navigation.scurve`, :mod:`~autopilot.navigation.reference`: jerk-limited straight
  segments in NED on simulated time, a leg queue and its preview horizon (``ReferenceHorizon``).
- :mod:`~autopilot.navigation.maneuvers`: takeoff, go-to, land and return as segment chains.
- :mod:`~autopilot.navigation.modes`: PX4 custom-mode encoding and DO_SET_MODE decoding.
- :mod:`~autopilot.navigation.arming`, :mod:`~autopilot.navigation.failsafe`,
  :mod:`~autopilot.navigation.land_detector`, :mod:`~autopilot.navigation.launch_grid`,
  :mod:`~autopilot.navigation.mission_executor`, :mod:`~autopilot.navigation.offboard`: pre-arm checks
  and automatic disarm, failsafe rules, landing detection, MIS_LAUNCH_GRID, missions, setpoint streams.
- :mod:`~autopilot.navigation.commander`: the mode machine, the facade the wiring and the command
  handlers call.

See docs/navigation.md.
"""

from autopilot.navigation.arming import VehicleHealth
from autopilot.navigation.commander import Commander
from autopilot.navigation.config import CONFIG_CLASSES, LandDetectorConfig, NavigationConfig
from autopilot.navigation.events import CommandOutcome

__all__ = [
    "CONFIG_CLASSES",
    "Commander",
    "CommandOutcome",
    "LandDetectorConfig",
    "NavigationConfig",
    "VehicleHealth",
]
