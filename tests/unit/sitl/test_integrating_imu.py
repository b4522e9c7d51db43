"""The IMU integrates over its sample period, so a touchdown's stop and levelling are felt."""

from __future__ import annotations

import math

from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2, quat_from_euler
from flightkit.transport import mavlink
from sitl.dynamics import PlantState
from sitl.plant import Plant, PlantConfig, frame_mean_motion


def test_frame_mean_motion_is_delta_velocity_and_delta_angle() -> None:
    q1 = tuple(quat_from_euler(0.0, 0.0, 0.01))
    start = PlantState(vel_ned_mps=(0.0, 0.0, 0.7), on_ground=False)
    end = PlantState(vel_ned_mps=(0.0, 0.0, 0.0), quat_wxyz=q1)  # type: ignore[arg-type]
    accel, rates = frame_mean_motion(start, end, 0.004)
    assert math.isclose(accel[2], -0.7 / 0.004)
    assert math.isclose(rates[2], 0.01 / 0.004, rel_tol=1e-6)
    assert abs(rates[0]) < 1e-9 and abs(rates[1]) < 1e-9


def test_touchdown_is_felt_by_the_accelerometer() -> None:
    # GIVEN a vehicle dropping onto the ground at 1 m/s with motors off and no noise
    plant = Plant(
        PlantConfig(load_airframe()).noiseless(),
        PlantState(pos_ned_m=(0.0, 0.0, -0.05), vel_ned_mps=(0.0, 0.0, 1.0), on_ground=False),
    )
    decoder = mavlink.MAVLink(None)
    accel_z = []
    # WHEN it falls and touches down
    for _ in range(50):
        for datagram in plant.frame():
            msg = decoder.parse_buffer(datagram)[0]
            if msg.get_type() == "HIL_SENSOR":
                accel_z.append(msg.zacc)
        plant.advance((0.0, 0.0, 0.0, 0.0))
    # THEN the accelerometer reads free fall, then the stop as one hard upward push, then rest
    assert plant.state.on_ground
    assert abs(accel_z[1]) < 1.0  # falling: only the drag of 1 m/s
    assert min(accel_z) < -100.0  # 1 m/s stopped within one 4 ms frame
    assert math.isclose(accel_z[-1], -GRAVITY_MPS2, abs_tol=1e-3)
