"""Ground contact at home: rest, lift-off, touchdown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightkit.airframe import Airframe
from flightkit.frames import GRAVITY_MPS2, euler_from_quat, quat_from_euler
from sitl.dynamics import PlantState, QuadrotorModel
from sitl.plant import Plant, PlantConfig
from tests.unit.sitl.helpers import hover_command, run


def test_on_the_ground_with_motors_off_nothing_moves_and_accel_reads_minus_g(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    end = run(model, PlantState(), (0.0, 0.0, 0.0, 0.0), 10.0, wind_ned_mps=(8.0, -3.0, 0.0))
    assert end == PlantState()  # no sinking, bouncing or sliding (not even in a 8.5 m/s wind)
    assert model.specific_force_frd(end) == pytest.approx((0.0, 0.0, -GRAVITY_MPS2), abs=1e-12)


def test_thrust_below_weight_stays_on_the_ground_and_above_lifts_off(airframe: Airframe) -> None:
    model = QuadrotorModel(airframe)
    c = hover_command(airframe)
    below = run(model, PlantState(), (0.99 * c,) * 4, 2.0)  # type: ignore[arg-type]
    above = run(model, PlantState(), (1.01 * c,) * 4, 2.0)  # type: ignore[arg-type]
    assert below.on_ground and below.pos_ned_m == (0.0, 0.0, 0.0)
    assert not above.on_ground and above.pos_ned_m[2] < -0.01


def test_full_motors_climb(airframe: Airframe) -> None:
    end = run(QuadrotorModel(airframe), PlantState(), (1.0, 1.0, 1.0, 1.0), 1.0)
    assert not end.on_ground
    assert end.pos_ned_m[2] < -2.0
    assert end.vel_ned_mps[2] < -2.0


def test_touchdown_stops_the_vehicle_level_and_records_the_descent_speed(dragless: Airframe) -> None:
    # GIVEN the vehicle 2 m up, tilted, yawed 50°, motors off
    model = QuadrotorModel(dragless)
    q = quat_from_euler(0.1, -0.05, math.radians(50.0))
    start = PlantState(pos_ned_m=(3.0, 4.0, -2.0), quat_wxyz=tuple(q), on_ground=False)
    # WHEN it falls and then sits for 2 s more
    end = run(model, start, (0.0, 0.0, 0.0, 0.0), 3.0)
    # THEN it rests on the ground where it fell, level with its yaw kept, and knows how hard it hit
    assert end.on_ground
    assert end.pos_ned_m == (3.0, 4.0, 0.0)
    assert end.vel_ned_mps == (0.0, 0.0, 0.0) and end.rates_frd_rps == (0.0, 0.0, 0.0)
    roll, pitch, yaw = euler_from_quat(np.array(end.quat_wxyz))
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert math.degrees(yaw) == pytest.approx(50.0, abs=0.5)
    assert end.touchdown_speed_mps == pytest.approx(math.sqrt(2 * GRAVITY_MPS2 * 2.0), abs=0.02)


def test_plant_counts_hard_and_gentle_landings(airframe: Airframe) -> None:
    c = hover_command(airframe)
    w = airframe.hover_rotor_speed_radps
    gentle = Plant(
        PlantConfig(airframe).noiseless(),
        PlantState(pos_ned_m=(0.0, 0.0, -0.05), vel_ned_mps=(0.0, 0.0, 0.3), rotor_speeds_radps=(w,) * 4,
                   on_ground=False),
    )
    hard = Plant(PlantConfig(airframe).noiseless(), PlantState(pos_ned_m=(0.0, 0.0, -3.0), on_ground=False))
    for _ in range(250):
        gentle.advance((0.98 * c,) * 4)  # type: ignore[arg-type]
        hard.advance((0.0, 0.0, 0.0, 0.0))
    assert (gentle.touchdowns, gentle.hard_landings) == (1, 0)
    assert (hard.touchdowns, hard.hard_landings) == (1, 1)
    assert hard.state.touchdown_speed_mps > 5.0
