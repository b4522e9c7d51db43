"""The flight pack: charge drawn by the motors' electrical power, voltage under load (pure, no I/O).

- Shaft power of the rotors: ``P_shaft = Σ d ω_i³`` (the reaction torque ``d ω²`` of eq 10 times ω).
- Electrical power: ``P = P_shaft / η + P_avionics`` (η = ``motor_efficiency``, motor × ESC).
- Voltage under load: ``V = E(soc) − I R``, with E the pack's open-circuit voltage (cells × the
  cell's curve) and R its internal resistance; the current that delivers P solves ``I (E − I R) = P``:
  ``I = (E − √(E² − 4 R P)) / 2R`` (beyond the pack's maximum power E²/4R it delivers that maximum).
- Charge: ``consumed += I dt`` (coulomb counting, as a smart battery's fuel gauge); the state of
  charge is ``1 − consumed / capacity``, clamped to [0, 1] for the voltage curve.
- Sag on thrust (``BatteryConfig.sag``): the ESCs hold the commanded rotor speed while the pack can
  drive it; the highest reachable speed is ``ω_max · min(1, V / V_ref)``
  (:meth:`Battery.speed_limit_frac`), V_ref = ``speed_reference_voltage_v``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from flightkit.airframe import Airframe, BatteryPack

SECONDS_PER_HOUR = 3600.0
BATTERY_RATE_HZ = 10.0
"""BATTERY_STATUS rate on the HIL link (simulated time)."""


@dataclass(frozen=True)
class BatteryConfig:
    """The pack the plant flies, whether its sag limits the motors, and the report rate."""

    pack: BatteryPack
    sag: bool = False
    rate_hz: float = BATTERY_RATE_HZ

    def with_capacity(self, capacity_mah: float) -> BatteryConfig:
        """The same pack with another capacity (mAh), e.g. a small one for a test."""
        return dataclasses.replace(self, pack=dataclasses.replace(self.pack, capacity_mah=capacity_mah))


@dataclass(frozen=True)
class BatteryReading:
    """What the pack's monitor reports (BATTERY_STATUS)."""

    voltage_v: float
    """Pack voltage under the present load (V)."""
    current_a: float
    """Current drawn (A)."""
    consumed_mah: float
    """Charge drawn since the start (mAh)."""
    energy_consumed_j: float
    """Energy drawn since the start (J)."""
    remaining_frac: float
    """Charge left, 0 … 1."""
    cells: int


def shaft_power_w(rotor_speeds_radps: tuple[float, ...], drag_torque_coeff_nm_s2: float) -> float:
    """Mechanical power the rotors take (W): Σ d ω³."""
    return drag_torque_coeff_nm_s2 * sum(w * w * w for w in rotor_speeds_radps)


class Battery:
    """One pack on simulated time, advanced by :meth:`advance` once per frame."""

    def __init__(self, pack: BatteryPack) -> None:
        self.pack = pack
        self.consumed_mah = 0.0
        self.energy_consumed_j = 0.0
        self.current_a = 0.0
        self.voltage_v = self.open_circuit_voltage_v

    @property
    def remaining_frac(self) -> float:
        """Charge left, 0 … 1."""
        return min(1.0, max(0.0, 1.0 - self.consumed_mah / self.pack.capacity_mah))

    @property
    def open_circuit_voltage_v(self) -> float:
        """Resting voltage of the pack at its present state of charge (V)."""
        pack = self.pack
        return pack.cells * float(np.interp(self.remaining_frac, pack.cell_ocv_soc, pack.cell_ocv_v))

    def advance(self, shaft_power_w: float, dt_s: float) -> None:
        """Draw the electrical power of ``shaft_power_w`` (W at the rotors) for ``dt_s`` seconds."""
        pack = self.pack
        power_w = shaft_power_w / pack.motor_efficiency + pack.avionics_power_w
        emf_v = self.open_circuit_voltage_v
        self.current_a = current = load_current_a(emf_v, pack.internal_resistance_ohm, power_w)
        self.voltage_v = emf_v - current * pack.internal_resistance_ohm
        self.consumed_mah += current * dt_s * 1000.0 / SECONDS_PER_HOUR
        self.energy_consumed_j += self.voltage_v * current * dt_s

    def speed_limit_frac(self) -> float:
        """The highest rotor speed the pack can drive now, as a fraction of ω_max (with sag)."""
        return min(1.0, self.voltage_v / self.pack.speed_reference_voltage_v)

    def reading(self) -> BatteryReading:
        """The pack's numbers now."""
        return BatteryReading(
            self.voltage_v, self.current_a, self.consumed_mah, self.energy_consumed_j, self.remaining_frac,
            self.pack.cells,
        )


def load_current_a(emf_v: float, resistance_ohm: float, power_w: float) -> float:
    """Current (A) at which a source of EMF ``emf_v`` (V) and resistance ``resistance_ohm`` delivers
    ``power_w``; its maximum-power current E / 2R when asked for more than it can give."""
    if resistance_ohm == 0.0:
        return power_w / emf_v
    disc = emf_v * emf_v - 4.0 * resistance_ohm * power_w
    return (emf_v - math.sqrt(max(0.0, disc))) / (2.0 * resistance_ohm)


def hover_endurance_s(
    pack: BatteryPack, airframe: Airframe, down_to_frac: float = 0.0, dt_s: float = 1.0
) -> float:
    """Seconds of hover (every rotor at the hover speed) from a full pack until ``down_to_frac`` of
    its charge is left, by the same model the plant flies."""
    if not 0.0 <= down_to_frac < 1.0:
        raise ValueError("down_to_frac must be in [0, 1)")
    battery = Battery(pack)
    w = airframe.hover_rotor_speed_radps
    power_w = shaft_power_w((w, w, w, w), airframe.drag_torque_coeff_nm_s2)
    t_s = 0.0
    while battery.remaining_frac > down_to_frac:
        battery.advance(power_w, dt_s)
        t_s += dt_s
    return t_s
