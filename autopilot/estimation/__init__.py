"""The autopilot's estimator: an error-state EKF (filterpy) over IMU, GPS, barometer and magnetometer.

``NavigationEkf(EkfConfig())``: :meth:`~NavigationEkf.predict` on every IMU sample, ``fuse_gps``,
``fuse_baro``, ``fuse_mag`` as samples arrive, :meth:`~NavigationEkf.state` for the controllers and
:attr:`~NavigationEkf.health` for arming and failsafes. See docs/estimator.md.
"""

from autopilot.estimation.config import EkfConfig
from autopilot.estimation.ekf import NavigationEkf
from autopilot.estimation.health import ChannelHealth, EkfHealth

__all__ = ["ChannelHealth", "EkfConfig", "EkfHealth", "NavigationEkf"]
