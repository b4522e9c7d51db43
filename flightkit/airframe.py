"""The airframe description, loaded from a TOML data file (default: the paper's Table 2).

The plant builds its true airframe from it (scaled by ``--mass-scale``, ``--inertia-scale`` and the
other model-error flags of docs/plant.md, "Scenario flags"); the
autopilot uses the unscaled file as its nominal model. The file's ``[battery]`` table describes the
flight pack (:class:`BatteryPack`, :func:`load_battery_pack`), which only the plant models.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightkit.frames import GRAVITY_MPS2

PAPER_AIRFRAME_PATH = Path(__file__).with_name("airframes") / "paper_quad.toml"
BATTERY_TABLE = "battery"


@dataclass(frozen=True)
class Airframe:
    """Rigid-body and rotor parameters of a "+" quadrotor (units in the names)."""

    mass_kg: float
    arm_length_m: float
    inertia_xx_kgm2: float
    inertia_yy_kgm2: float
    inertia_zz_kgm2: float
    thrust_coeff_n_s2: float
    drag_torque_coeff_nm_s2: float
    rotor_speed_max_radps: float
    motor_time_constant_s: float
    drag_coeff_xy_n_s_per_m: float
    drag_coeff_z_n_s_per_m: float

    @property
    def inertia_kgm2(self) -> np.ndarray:
        """Diagonal inertia tensor (3×3, body FRD, kg m²)."""
        return np.diag([self.inertia_xx_kgm2, self.inertia_yy_kgm2, self.inertia_zz_kgm2])

    @property
    def hover_rotor_speed_radps(self) -> float:
        """Rotor speed at which four rotors carry the weight (rad/s)."""
        return math.sqrt(self.mass_kg * GRAVITY_MPS2 / (4.0 * self.thrust_coeff_n_s2))

    @property
    def max_thrust_n(self) -> float:
        """Collective thrust with every rotor at full speed (N)."""
        return 4.0 * self.thrust_coeff_n_s2 * self.rotor_speed_max_radps**2

    def scaled(
        self, mass_scale: float = 1.0, inertia_scale: float = 1.0, thrust_coeff_scale: float = 1.0,
        torque_coeff_scale: float = 1.0, motor_tau_scale: float = 1.0, motor_max_scale: float = 1.0,
        drag_scale: float = 1.0,
    ) -> Airframe:
        """A copy with parameters multiplied (model uncertainty): mass, the three inertias, the rotor
        thrust coefficient b, the drag-torque coefficient d, the motor time constant, the maximum rotor
        speed and both linear drag coefficients. A scale of 1 leaves its value exactly as it was."""
        return dataclasses.replace(
            self,
            mass_kg=self.mass_kg * mass_scale,
            inertia_xx_kgm2=self.inertia_xx_kgm2 * inertia_scale,
            inertia_yy_kgm2=self.inertia_yy_kgm2 * inertia_scale,
            inertia_zz_kgm2=self.inertia_zz_kgm2 * inertia_scale,
            thrust_coeff_n_s2=self.thrust_coeff_n_s2 * thrust_coeff_scale,
            drag_torque_coeff_nm_s2=self.drag_torque_coeff_nm_s2 * torque_coeff_scale,
            motor_time_constant_s=self.motor_time_constant_s * motor_tau_scale,
            rotor_speed_max_radps=self.rotor_speed_max_radps * motor_max_scale,
            drag_coeff_xy_n_s_per_m=self.drag_coeff_xy_n_s_per_m * drag_scale,
            drag_coeff_z_n_s_per_m=self.drag_coeff_z_n_s_per_m * drag_scale,
        )


@dataclass(frozen=True)
class BatteryPack:
    """A LiPo flight pack and the electrical side of the motors (units in the names).

    ``cell_ocv_v`` is the resting voltage of one cell at the states of charge ``cell_ocv_soc``
    (0 empty … 1 full, increasing), linear in between.
    """

    cells: int
    capacity_mah: float
    internal_resistance_ohm: float
    motor_efficiency: float
    avionics_power_w: float
    speed_reference_voltage_v: float
    cell_ocv_soc: tuple[float, ...]
    cell_ocv_v: tuple[float, ...]

    def __post_init__(self) -> None:
        soc, ocv = self.cell_ocv_soc, self.cell_ocv_v
        if len(soc) < 2 or len(soc) != len(ocv) or soc[0] != 0.0 or soc[-1] != 1.0:
            raise ValueError("cell_ocv_soc must run from 0 to 1 with one cell_ocv_v per point")
        if any(b <= a for a, b in zip(soc, soc[1:], strict=False)):
            raise ValueError("cell_ocv_soc must increase")
        if self.cells < 1 or self.capacity_mah <= 0.0 or self.internal_resistance_ohm < 0.0:
            raise ValueError("a pack needs cells >= 1, capacity_mah > 0 and internal_resistance_ohm >= 0")
        if not 0.0 < self.motor_efficiency <= 1.0 or self.speed_reference_voltage_v <= 0.0:
            raise ValueError("motor_efficiency must be in (0, 1] and speed_reference_voltage_v > 0")

    @property
    def full_voltage_v(self) -> float:
        """Resting voltage of the full pack (V)."""
        return self.cells * self.cell_ocv_v[-1]


def _read(path: Path) -> dict[str, object]:
    with open(path, "rb") as f:
        return tomllib.load(f)


def _check_keys(path: Path, what: str, data: dict[str, object], cls: type) -> None:
    names = {f.name for f in dataclasses.fields(cls)}
    if set(data) != names:
        raise ValueError(
            f"{path}{what}: missing {sorted(names - set(data))}, unknown {sorted(set(data) - names)}"
        )


def load_airframe(path: Path = PAPER_AIRFRAME_PATH) -> Airframe:
    """Load an airframe file; unknown or missing keys raise ``ValueError`` naming them."""
    data = {k: v for k, v in _read(path).items() if k != BATTERY_TABLE}
    _check_keys(path, "", data, Airframe)
    return Airframe(**{k: float(v) for k, v in data.items()})  # type: ignore[arg-type]


def load_battery_pack(path: Path = PAPER_AIRFRAME_PATH) -> BatteryPack:
    """The ``[battery]`` table of an airframe file; a missing table, or unknown, missing or
    inconsistent keys raise ``ValueError``."""
    data = _read(path).get(BATTERY_TABLE)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: no [{BATTERY_TABLE}] table")
    _check_keys(path, f" [{BATTERY_TABLE}]", data, BatteryPack)
    return BatteryPack(
        cells=int(data["cells"]),
        capacity_mah=float(data["capacity_mah"]),
        internal_resistance_ohm=float(data["internal_resistance_ohm"]),
        motor_efficiency=float(data["motor_efficiency"]),
        avionics_power_w=float(data["avionics_power_w"]),
        speed_reference_voltage_v=float(data["speed_reference_voltage_v"]),
        cell_ocv_soc=tuple(float(v) for v in data["cell_ocv_soc"]),
        cell_ocv_v=tuple(float(v) for v in data["cell_ocv_v"]),
    )
