"""The airframe description, loaded from a TOML data file (default: the paper's Table 2).

The plant builds its true airframe from it (scaled by ``--mass-scale`` / ``--inertia-scale``); the
autopilot uses the unscaled file as its nominal model.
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

    def scaled(self, mass_scale: float = 1.0, inertia_scale: float = 1.0) -> Airframe:
        """A copy with mass and inertia multiplied (model uncertainty)."""
        return dataclasses.replace(
            self,
            mass_kg=self.mass_kg * mass_scale,
            inertia_xx_kgm2=self.inertia_xx_kgm2 * inertia_scale,
            inertia_yy_kgm2=self.inertia_yy_kgm2 * inertia_scale,
            inertia_zz_kgm2=self.inertia_zz_kgm2 * inertia_scale,
        )


def load_airframe(path: Path = PAPER_AIRFRAME_PATH) -> Airframe:
    """Load an airframe file; unknown or missing keys raise ``ValueError`` naming them."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    names = {f.name for f in dataclasses.fields(Airframe)}
    if set(data) != names:
        raise ValueError(
            f"{path}: missing {sorted(names - set(data))}, unknown {sorted(set(data) - names)}"
        )
    return Airframe(**{k: float(v) for k, v in data.items()})
