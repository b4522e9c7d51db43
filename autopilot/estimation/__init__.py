"""The autopilot's estimator: an error-state EKF (filterpy) over IMU, GPS, barometer and magnetometer.

``NavigationEkf(EkfConfig())``: :meth:`~NavigationEkf.predict` on every IMU sample,
:meth:`~NavigationEkf.fuse` with the samples that came with it (or ``fuse_gps``, ``fuse_baro``,
``fuse_mag``), :meth:`~NavigationEkf.state` for the controllers and :attr:`~NavigationEkf.health`
for arming and failsafes. See docs/estimator.md.
"""

from autopilot.estimation.config import EkfConfig
from autopilot.estimation.ekf import FusionResult, NavigationEkf
from autopilot.estimation.health import ChannelHealth, EkfHealth

__all__ = ["ChannelHealth", "EkfConfig", "EkfHealth", "FusionResult", "NavigationEkf"]
