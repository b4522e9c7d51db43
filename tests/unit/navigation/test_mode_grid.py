"""COM_MODE_GRID: a mode change commanded in the air waits for the next instant of a grid of vehicle
time, so a ground station commanding it anywhere in the cell flies the same flight (gcs fly-step)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from autopilot.navigation import modes
from autopilot.navigation.offboard import OffboardSetpoint

from .conftest import HEALTHY, IdealVehicle

STREAMING = dataclasses.replace(HEALTHY, offboard_signal_ok=True)
STEP_2M_NORTH = OffboardSetpoint(pos_ned_m=(2.0, 0.0, -5.0), vel_ned_mps=(0.0, 0.0, 0.0))
"""Position with zero velocity: a step of the reference (a position alone this far is a goto)."""


def hovering_on_a_grid(make_vehicle: Callable[..., IdealVehicle], grid_s: float = 1.0) -> IdealVehicle:
    """Taken off to 5 m and holding in AUTO.LOITER, with COM_MODE_GRID ``grid_s``; at 10 s."""
    vehicle = make_vehicle(mode_grid_s=grid_s)
    c = vehicle.commander
    assert c.arm().accepted and c.takeoff(None).accepted
    vehicle.run_for(10.0 - vehicle.t_s)
    assert c.mode == modes.LOITER
    return vehicle


def stream_until(vehicle: IdealVehicle, sp: OffboardSetpoint, t_s: float) -> None:
    """Send ``sp`` at every step until vehicle time ``t_s``."""
    vehicle.health = STREAMING
    while vehicle.t_s < t_s - 1e-9:
        vehicle.commander.offboard_setpoint(sp)
        vehicle.step()


def test_offboard_commanded_anywhere_in_the_cell_steps_the_reference_at_the_next_instant(
    make_vehicle: Callable[..., IdealVehicle],
) -> None:
    logs = []
    for command_s in (10.1, 10.96):
        # GIVEN a hover with a 1 s grid and a step setpoint streaming WHEN OFFBOARD is commanded
        vehicle = hovering_on_a_grid(make_vehicle)
        c = vehicle.commander
        stream_until(vehicle, STEP_2M_NORTH, command_s)
        assert c.set_mode(*modes.OFFBOARD).accepted
        # THEN the vehicle holds in AUTO.LOITER until 11 s
        stream_until(vehicle, STEP_2M_NORTH, 11.0)
        assert c.mode == modes.LOITER and vehicle.pos_ned_m == pytest.approx([0.0, 0.0, -5.0])
        # AND at 11 s it is in OFFBOARD with the reference at the target, at rest: a step
        stream_until(vehicle, STEP_2M_NORTH, 11.02)
        ref = c.reference(round(11.0e6), 0.02, 3)
        assert c.mode == modes.OFFBOARD
        assert np.array_equal(ref.pos_ned_m, np.tile([2.0, 0.0, -5.0], (4, 1))) and not ref.vel_ned_mps.any()
        stream_until(vehicle, STEP_2M_NORTH, 13.0)
        logs.append([(t, p.tolist(), mode) for t, p, _, mode in vehicle.log if t >= 10.98])
    # AND both flights are the same from the step on
    assert logs[0] == logs[1]


def test_a_landing_commanded_in_the_air_waits_for_the_instant(
    make_vehicle: Callable[..., IdealVehicle],
) -> None:
    vehicle = hovering_on_a_grid(make_vehicle)
    c = vehicle.commander
    vehicle.run_for(0.3)
    # WHEN NAV_LAND comes at 10.3 s THEN it is accepted and the vehicle keeps holding until 11 s
    assert c.land().accepted
    vehicle.run_for(11.0 - vehicle.t_s)
    assert c.mode == modes.LOITER
    vehicle.step()
    assert c.mode == modes.LAND
    vehicle.run_until(lambda: not c.armed, timeout_s=20.0)


def test_a_failsafe_or_a_newer_command_replaces_the_waiting_change(
    make_vehicle: Callable[..., IdealVehicle],
) -> None:
    vehicle = hovering_on_a_grid(make_vehicle)
    c = vehicle.commander
    # GIVEN a landing waiting for 11 s WHEN the operator asks for the mode the vehicle is in
    assert c.land().accepted
    assert c.set_mode(*modes.LOITER).accepted
    vehicle.run_for(2.0)
    # THEN the landing is cancelled
    assert c.mode == modes.LOITER and vehicle.height_m == pytest.approx(5.0)
    # WHEN a landing waits and the GCS link is lost (NAV_DLL_ACT: return)
    assert c.land().accepted
    vehicle.health = dataclasses.replace(HEALTHY, gcs_link_ok=False)
    vehicle.step()
    # THEN the failsafe acts at once and the waiting landing is dropped
    assert c.mode == modes.RTL
    vehicle.run_for(2.0)
    assert c.mode == modes.RTL


def test_without_a_grid_a_mode_change_is_at_once(hovering: IdealVehicle) -> None:
    assert hovering.commander.land().accepted and hovering.commander.mode == modes.LAND


def test_on_the_ground_a_mode_change_is_at_once(make_vehicle: Callable[..., IdealVehicle]) -> None:
    c = make_vehicle(mode_grid_s=1.0).commander
    assert c.set_mode(*modes.OFFBOARD).accepted and c.mode == modes.OFFBOARD
