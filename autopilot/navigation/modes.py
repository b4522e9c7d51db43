"""Flight modes in PX4's encoding, so MAVSDK and QGroundControl read and set them without special cases.

HEARTBEAT.custom_mode = main mode << 16 | sub mode << 24. DO_SET_MODE (176) carries base_mode in
param1 (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED must be set), the main mode in param2 and the sub mode in
param3, as floats.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink


class MainMode(IntEnum):
    """PX4 main modes."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(IntEnum):
    """PX4 sub modes of AUTO."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class FlightMode(NamedTuple):
    """A (main, sub) mode pair; sub is 0 for main modes without sub modes."""

    main: int
    sub: int

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of this mode."""
        return encode_custom_mode(self.main, self.sub)

    @property
    def name(self) -> str:
        """Readable name, e.g. ``AUTO.MISSION``."""
        try:
            main = MainMode(self.main).name
        except ValueError:
            return f"mode {self.main}.{self.sub}"
        if self.main == MainMode.AUTO:
            try:
                return f"AUTO.{AutoSubMode(self.sub).name}"
            except ValueError:
                return f"AUTO.{self.sub}"
        return main


POSCTL = FlightMode(MainMode.POSCTL, 0)
TAKEOFF = FlightMode(MainMode.AUTO, AutoSubMode.TAKEOFF)
LOITER = FlightMode(MainMode.AUTO, AutoSubMode.LOITER)
MISSION = FlightMode(MainMode.AUTO, AutoSubMode.MISSION)
RTL = FlightMode(MainMode.AUTO, AutoSubMode.RTL)
LAND = FlightMode(MainMode.AUTO, AutoSubMode.LAND)
OFFBOARD = FlightMode(MainMode.OFFBOARD, 0)

SUPPORTED_MODES: frozenset[FlightMode] = frozenset({POSCTL, TAKEOFF, LOITER, MISSION, RTL, LAND, OFFBOARD})
"""Modes this autopilot flies. POSCTL holds position like LOITER (there are no sticks to follow).
OFFBOARD is a guided mode (ArduPilot's GUIDED): it holds position like LOITER and flies NAV_TAKEOFF
and DO_REPOSITION without leaving OFFBOARD, and follows SET_POSITION_TARGET_* streams
(docs/navigation.md)."""


def encode_custom_mode(main: int, sub: int) -> int:
    """PX4 custom_mode: main << 16 | sub << 24."""
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def decode_custom_mode(custom_mode: int) -> FlightMode:
    """The (main, sub) pair of a PX4 custom_mode."""
    return FlightMode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def decode_set_mode(base_mode: float, custom_main: float, custom_sub: float) -> FlightMode:
    """The mode a DO_SET_MODE asks for (params 1-3); ``ValueError`` with a reason if it asks for none.

    A NaN sub mode counts as 0 (main modes without sub modes).
    """
    if not math.isfinite(base_mode) or not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        raise ValueError("only custom modes can be set")
    sub = 0.0 if math.isnan(custom_sub) else custom_sub
    for value in (custom_main, sub):
        if not math.isfinite(value) or not float(value).is_integer() or not 0 <= value <= 255:
            raise ValueError(f"bad mode number {value}")
    return FlightMode(int(custom_main), int(sub))
