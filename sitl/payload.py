"""Payload changes: the vehicle's mass changes by a given amount at a given simulated time.

``--payload-change KG@T_S`` (repeatable): KG < 0 drops that much payload, KG > 0 picks it up, at
T_S seconds of simulated time. Only the mass changes: inertia, drag and the centre of gravity stay
(a payload hung at the centre of gravity whose own inertia is small). The plant flies a new
:class:`sitl.dynamics.QuadrotorModel` from the first IMU frame at or after T_S (docs/plant.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PayloadChange:
    """The mass changes by ``mass_kg`` (negative: a drop) at ``at_s`` (simulated s)."""

    mass_kg: float
    at_s: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.mass_kg):
            raise ValueError(f"mass change {self.mass_kg:g} kg is not a finite number")
        if not (math.isfinite(self.at_s) and self.at_s >= 0.0):
            raise ValueError(f"time {self.at_s:g} s is not >= 0")


def parse_payload_change(text: str) -> PayloadChange:
    """``KG@T_S`` (e.g. ``-0.2@30``: 0.2 kg dropped at 30 s); ``ValueError`` saying what is wrong."""
    mass, sep, at = text.partition("@")
    try:
        if not sep:
            raise ValueError
        return PayloadChange(float(mass), float(at))
    except ValueError as exc:
        detail = f": {exc}" if str(exc) and "could not convert" not in str(exc) else ""
        raise ValueError(f"{text!r} is not KG@T_S{detail}") from None


def masses_after(mass_kg: float, changes: tuple[PayloadChange, ...]) -> list[tuple[float, float]]:
    """(time s, mass kg from then on) after each change in time order, from the initial ``mass_kg``;
    ``ValueError`` if the mass would reach 0 or below."""
    out = []
    for change in sorted(changes, key=lambda c: c.at_s):
        mass_kg += change.mass_kg
        if mass_kg <= 0.0:
            raise ValueError(f"payload change {change.mass_kg:g} kg at {change.at_s:g} s leaves "
                             f"{mass_kg:g} kg: the mass must stay > 0")
        out.append((change.at_s, mass_kg))
    return out
