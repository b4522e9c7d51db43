"""Small builders shared by the plant's unit tests."""

from __future__ import annotations

from flightkit.airframe import Airframe
from flightkit.frames import Vec3
from sitl.dynamics import MotorCommands, PlantState, QuadrotorModel


def hover_command(airframe: Airframe) -> float:
    """The normalised command that holds a rotor at the hover speed."""
    return airframe.hover_rotor_speed_radps / airframe.rotor_speed_max_radps


def airborne_at_hover(airframe: Airframe, down_m: float = -10.0) -> PlantState:
    """Level, at rest, ``-down_m`` metres up, every rotor already at the hover speed."""
    w = airframe.hover_rotor_speed_radps
    return PlantState(pos_ned_m=(0.0, 0.0, down_m), rotor_speeds_radps=(w, w, w, w), on_ground=False)


def run(
    model: QuadrotorModel, state: PlantState, commands: MotorCommands, duration_s: float,
    dt_s: float = 0.001, wind_ned_mps: Vec3 = (0.0, 0.0, 0.0),
) -> PlantState:
    """``state`` after ``duration_s`` of fixed steps with the commands held."""
    for _ in range(round(duration_s / dt_s)):
        state = model.step(state, commands, dt_s, wind_ned_mps)
    return state
