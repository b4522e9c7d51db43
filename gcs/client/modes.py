"""Flight modes in PX4's ``custom_mode`` encoding: ``main << 16 | sub << 24``."""

from __future__ import annotations

from dataclasses import dataclass

MAIN_MODES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
AUTO_SUB_MODES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}
AUTO = 4


@dataclass(frozen=True)
class FlightMode:
    """A PX4-style mode: main mode and (for AUTO) sub mode."""

    main: int
    sub: int = 0

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode:
        """Decode HEARTBEAT.custom_mode."""
        return cls((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

    @classmethod
    def from_name(cls, name: str) -> FlightMode:
        """Parse ``POSCTL`` or ``AUTO.MISSION`` (case-insensitive); ``ValueError`` if unknown."""
        main_name, _, sub_name = name.upper().partition(".")
        mains = {v: k for k, v in MAIN_MODES.items()}
        subs = {v: k for k, v in AUTO_SUB_MODES.items()}
        if main_name not in mains or (sub_name and (main_name != "AUTO" or sub_name not in subs)):
            raise ValueError(f"unknown mode {name!r}")
        return cls(mains[main_name], subs[sub_name] if sub_name else 0)

    @property
    def custom_mode(self) -> int:
        """The HEARTBEAT.custom_mode value."""
        return self.main << 16 | self.sub << 24

    def __str__(self) -> str:
        main = MAIN_MODES.get(self.main, f"MODE{self.main}")
        if self.main == AUTO and self.sub:
            return f"{main}.{AUTO_SUB_MODES.get(self.sub, self.sub)}"
        return main


AUTO_TAKEOFF = FlightMode(AUTO, 2)
AUTO_LOITER = FlightMode(AUTO, 3)
AUTO_MISSION = FlightMode(AUTO, 4)
AUTO_RTL = FlightMode(AUTO, 5)
AUTO_LAND = FlightMode(AUTO, 6)
POSCTL = FlightMode(3)
OFFBOARD = FlightMode(6)
