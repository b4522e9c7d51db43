"""Fixtures for the plant's unit tests."""

from __future__ import annotations

import dataclasses

import pytest

from flightkit.airframe import Airframe, load_airframe


@pytest.fixture
def airframe() -> Airframe:
    """The paper's airframe (Table 2)."""
    return load_airframe()


@pytest.fixture
def dragless(airframe: Airframe) -> Airframe:
    """The paper's airframe without aerodynamic drag."""
    return dataclasses.replace(airframe, drag_coeff_xy_n_s_per_m=0.0, drag_coeff_z_n_s_per_m=0.0)
