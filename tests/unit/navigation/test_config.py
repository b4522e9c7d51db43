"""The navigation's parameters: contract-fixed names, no clash with the other modules' names, and
new values taking effect in flight."""

from __future__ import annotations

import fnmatch

import numpy as np
import pytest

from autopilot.navigation.config import CONFIG_CLASSES, NavigationConfig
from autopilot.paramspec import config_from_values, specs_of
from flightkit.controllers import CONTROLLERS
from flightkit.frames import ned_to_geodetic

from .conftest import HOME, IdealVehicle

CONTRACT_CTRL_TYPES = {"pid": 0, "mpc": 1, "lqr": 2, "mpc-att": 3}
"""CTRL_TYPE's values as shared/CONTRACT.md fixes them."""
OTHER_MODULES = [
    "MPC_XY_P",
    "MPC_XY_VEL_*",
    "MPC_Z_P",
    "MPC_Z_VEL_*",
    "MPC_TILTMAX_AIR",
    "MC_*",
    "LMPC_*",
    "EKF_*",
]


def all_specs():
    return [spec for cls in CONFIG_CLASSES for spec in specs_of(cls)]


def test_contract_fixed_parameters() -> None:
    specs = {s.name: s for s in all_specs()}
    ctrl = specs["CTRL_TYPE"]
    assert (ctrl.param_type, ctrl.default, ctrl.min_value) == ("INT32", 1, 0)
    assert ctrl.max_value == len(CONTROLLERS) - 1 >= 1  # every registered controller, PID and MPC at least
    assert {c.name: c.ctrl_type for c in CONTROLLERS}.items() <= CONTRACT_CTRL_TYPES.items()
    acc = specs["NAV_ACC_RAD"]
    assert (acc.param_type, acc.default, acc.unit) == ("REAL32", 0.5, "m")
    assert specs["MPC_XY_CRUISE"].default == 2.0 and specs["COM_DISARM_LAND"].unit == "s"


def test_names_are_unique_short_and_clear_of_the_other_modules() -> None:
    names = [s.name for s in all_specs()]
    assert len(names) == len(set(names))
    assert all(len(n) <= 16 for n in names)
    assert not [n for n in names if any(fnmatch.fnmatch(n, pattern) for pattern in OTHER_MODULES)]
    assert all(s.description and s.min_value <= s.default <= s.max_value for s in all_specs())


def test_config_rebuilds_from_parameter_values() -> None:
    config = config_from_values(NavigationConfig, {"MPC_XY_CRUISE": 3.5, "CTRL_TYPE": 0.0})
    assert (
        config.cruise_speed_mps == 3.5
        and config.controller_type == 0
        and isinstance(config.controller_type, int)
    )


def test_new_cruise_speed_applies_to_the_next_leg(hovering: IdealVehicle) -> None:
    c = hovering.commander
    c.update_config(config_from_values(NavigationConfig, {"MPC_XY_CRUISE": 3.0}))
    c.reposition(*ned_to_geodetic(np.array([30.0, 0.0, -5.0]), *HOME))
    hovering.run_for(15.0)
    assert max(np.linalg.norm(v) for _, _, v, _ in hovering.log) == pytest.approx(3.0)
