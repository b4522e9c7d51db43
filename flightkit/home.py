"""Geodetic points, the local frame's origin and home: one definition for the plant, the autopilot and
the ground stations.

- :class:`GeodeticPoint`: latitude, longitude (degrees) and altitude (m AMSL). The plant's start
  position and the autopilot's local NED origin are such points; :meth:`GeodeticPoint.ned_of` and
  :meth:`GeodeticPoint.geodetic_of` convert around one with the paper's eq (2) (flat earth).
- :class:`Home`: where the vehicle launched from (HOME_POSITION), geodetic and in the local NED frame
  (the frame of LOCAL_POSITION_NED, whose origin is where the estimator started, not home).
  :func:`home_position_message` and :func:`home_from_message` are HOME_POSITION's codec.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightkit.frames import geodetic_to_ned, ned_to_geodetic
from flightkit.mavfields import int32
from flightkit.transport import mavlink

_HOME_QUAT_WXYZ = [1.0, 0.0, 0.0, 0.0]  # HOME_POSITION's surface orientation: level (not used)


@dataclass(frozen=True)
class GeodeticPoint:
    """A point on the earth: latitude, longitude (degrees) and altitude (m AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def ned_of(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """NED metres (3,) of a geodetic point around this one."""
        return geodetic_to_ned(lat_deg, lon_deg, alt_m, self.lat_deg, self.lon_deg, self.alt_m)

    def geodetic_of(self, pos_ned_m: np.ndarray | tuple[float, float, float]) -> GeodeticPoint:
        """The geodetic point at NED metres ``pos_ned_m`` around this one."""
        return GeodeticPoint(*ned_to_geodetic(np.asarray(pos_ned_m, dtype=float), *self.astuple()))

    def astuple(self) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL)."""
        return (self.lat_deg, self.lon_deg, self.alt_m)


@dataclass(frozen=True)
class Home:
    """Home (HOME_POSITION): geodetic (degrees, m AMSL) and in the local NED frame (m).

    The local coordinates are 0 where a sender gives none (a ground station that knows only the
    geodetic home).
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0

    @classmethod
    def at(cls, origin: GeodeticPoint, pos_ned_m: tuple[float, float, float]) -> Home:
        """Home at local NED ``pos_ned_m`` of the frame whose origin is ``origin``."""
        point = origin.geodetic_of(pos_ned_m)
        return cls(point.lat_deg, point.lon_deg, point.alt_m, *(float(v) for v in pos_ned_m))

    @property
    def point(self) -> GeodeticPoint:
        """Home as a geodetic point."""
        return GeodeticPoint(self.lat_deg, self.lon_deg, self.alt_amsl_m)

    @property
    def ned_m(self) -> tuple[float, float, float]:
        """Home in the local NED frame (m)."""
        return (self.north_m, self.east_m, self.down_m)

    def height_above_m(self, down_m: float) -> float:
        """Height (m) above home of a local NED down coordinate."""
        return self.down_m - down_m


def home_position_message(home: Home, time_usec: int) -> mavlink.MAVLink_home_position_message:
    """HOME_POSITION: latitude, longitude (degE7), altitude (mm AMSL) and x/y/z in the local frame (a
    home that is not finite: INT32_MAX, NaN, :mod:`flightkit.mavfields`)."""
    return mavlink.MAVLink_home_position_message(
        int32(home.lat_deg * 1e7), int32(home.lon_deg * 1e7), int32(home.alt_amsl_m * 1000),
        home.north_m, home.east_m, home.down_m, _HOME_QUAT_WXYZ, 0.0, 0.0, 0.0, time_usec,
    )


def home_from_message(msg: mavlink.MAVLink_message) -> Home:
    """HOME_POSITION → :class:`Home`."""
    return Home(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3, msg.x, msg.y, msg.z)
