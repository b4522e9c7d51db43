"""OFFBOARD following a setpoint stream (SET_POSITION_TARGET_*, as MAVSDK's offboard plugin sends it),
flown by the ideal vehicle: position jumps flown as gotos, small steps and velocities followed at once,
a climb from the ground, heading, and the hold when the stream stops."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import modes
from autopilot.navigation.offboard import OffboardSetpoint

from .conftest import HEALTHY, IdealVehicle

STREAMING = dataclasses.replace(HEALTHY, offboard_signal_ok=True)


def stream(vehicle: IdealVehicle, sp: OffboardSetpoint, seconds: float) -> None:
    """Send ``sp`` at every step for ``seconds`` (a stream repeats its setpoint)."""
    vehicle.health = STREAMING
    for _ in range(round(seconds / 0.02)):
        vehicle.commander.offboard_setpoint(sp)
        vehicle.step()


def ref_speeds(vehicle: IdealVehicle, since: int) -> np.ndarray:
    return np.array([np.linalg.norm(v) for _, _, v, _ in vehicle.log[since:]])


@pytest.fixture
def offboard(hovering: IdealVehicle) -> IdealVehicle:
    """Hovering at 5 m in OFFBOARD, no setpoint yet."""
    assert hovering.commander.set_mode(*modes.OFFBOARD).accepted
    hovering.run_for(0.5)
    return hovering


def test_a_far_position_setpoint_is_flown_as_a_goto_within_the_speed_limit(offboard: IdealVehicle) -> None:
    c = offboard.commander
    n = len(offboard.log)
    # WHEN a stream asks for 10 m north at 5 m
    stream(offboard, OffboardSetpoint(pos_ned_m=(10.0, 0.0, -5.0)), 10.0)
    # THEN the vehicle flies there at no more than the cruise speed and stays in OFFBOARD
    assert offboard.pos_ned_m == pytest.approx([10.0, 0.0, -5.0], abs=1e-6)
    assert ref_speeds(offboard, n).max() == pytest.approx(c.config.limits().speed_xy_mps, rel=1e-3)
    assert c.mode == modes.OFFBOARD and "Offboard: following setpoints" in offboard.texts()


def test_a_small_position_step_is_taken_at_once(offboard: IdealVehicle) -> None:
    stream(offboard, OffboardSetpoint(pos_ned_m=(0.4, 0.3, -5.2)), 0.1)
    ref = offboard.commander.reference(offboard.time_us, 0.05, 2)
    assert ref.pos_ned_m[0] == pytest.approx([0.4, 0.3, -5.2]) and not ref.vel_ned_mps.any()


def test_a_velocity_setpoint_moves_the_reference_at_that_velocity(offboard: IdealVehicle) -> None:
    c = offboard.commander
    start = offboard.pos_ned_m.copy()
    # WHEN a stream asks for 1 m/s north and 0.5 m/s up (no positions)
    stream(offboard, OffboardSetpoint(vel_ned_mps=(1.0, 0.0, -0.5)), 3.0)
    # THEN the reference moves at that velocity from where the vehicle was, with it as preview
    assert offboard.pos_ned_m - start == pytest.approx([3.0, 0.0, -1.5], abs=1e-6)
    ref = c.reference(offboard.time_us, 0.05, 20)
    assert ref.vel_ned_mps == pytest.approx(np.tile([1.0, 0.0, -0.5], (21, 1)))
    assert ref.pos_ned_m[-1] - ref.pos_ned_m[0] == pytest.approx([1.0, 0.0, -0.5])


def test_mixed_axes_hold_the_altitude_given_and_move_horizontally(offboard: IdealVehicle) -> None:
    stream(offboard, OffboardSetpoint(pos_ned_m=(None, None, -6.0), vel_ned_mps=(0.0, 1.0, None)), 2.0)
    assert offboard.pos_ned_m[2] == pytest.approx(-6.0)
    assert offboard.vel_ned_mps[:2] == pytest.approx([0.0, 1.0])


def test_heading_and_heading_rate(offboard: IdealVehicle) -> None:
    c = offboard.commander
    stream(offboard, OffboardSetpoint(pos_ned_m=(0.0, 0.0, -5.0), yaw_rad=1.0), 0.1)
    assert c.reference(offboard.time_us, 0.05, 1).yaw_rad[0] == pytest.approx(1.0)
    stream(offboard, OffboardSetpoint(pos_ned_m=(0.0, 0.0, -5.0), yaw_rate_rps=0.5), 2.0)
    assert c.reference(offboard.time_us, 0.05, 1).yaw_rad[0] == pytest.approx(2.0, abs=0.02)


def test_stream_lost_holds_in_auto_loiter(offboard: IdealVehicle) -> None:
    c = offboard.commander
    stream(offboard, OffboardSetpoint(vel_ned_mps=(2.0, 0.0, 0.0)), 2.0)
    # WHEN the setpoints stop arriving (COM_OF_LOSS_T passed)
    offboard.health = HEALTHY
    offboard.run_for(3.0)
    # THEN the vehicle brakes, holds and says why
    assert c.mode == modes.LOITER and "Failsafe: offboard setpoints lost, holding" in offboard.texts()
    assert offboard.vel_ned_mps == pytest.approx([0.0, 0.0, 0.0])


def test_setpoints_outside_offboard_are_kept_for_when_it_is_entered(hovering: IdealVehicle) -> None:
    c = hovering.commander
    stream(hovering, OffboardSetpoint(pos_ned_m=(0.5, 0.0, -5.0)), 1.0)
    assert c.mode == modes.LOITER and hovering.pos_ned_m[0] == pytest.approx(0.0)
    c.set_mode(*modes.OFFBOARD)
    hovering.run_for(1.0)  # the stream still counts as arriving; nothing new is sent
    assert hovering.health.offboard_signal_ok
    assert hovering.pos_ned_m == pytest.approx([0.5, 0.0, -5.0])


def test_armed_in_offboard_a_setpoint_above_the_ground_climbs_to_it(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    # GIVEN setpoints on the ground level: the vehicle stays put
    stream(vehicle, OffboardSetpoint(pos_ned_m=(0.0, 0.0, 0.0)), 1.0)
    assert vehicle.height_m == 0.0 and not c.motors_engaged
    # WHEN the stream asks for 3 m north, 4 m up
    stream(vehicle, OffboardSetpoint(pos_ned_m=(3.0, 0.0, -4.0)), 8.0)
    path = np.array([p for _, p, _, _ in vehicle.log])
    # THEN it climbs vertically to 4 m first, then goes there, all in OFFBOARD
    climbing = (-path[:, 2] > 1e-6) & (-path[:, 2] < 4.0 - 1e-3)
    assert climbing.any() and np.abs(path[climbing, 0]).max() == 0.0
    assert vehicle.pos_ned_m == pytest.approx([3.0, 0.0, -4.0], abs=1e-6) and c.mode == modes.OFFBOARD


def test_a_descending_velocity_lands_and_disarms(offboard: IdealVehicle) -> None:
    c = offboard.commander
    stream(offboard, OffboardSetpoint(vel_ned_mps=(0.0, 0.0, 1.0)), 12.0)
    assert "Landing detected" in offboard.texts() and not c.armed
    assert math.isclose(offboard.height_m, 0.0, abs_tol=1e-9)


def test_a_far_target_whose_heading_changes_with_every_message_is_reached(offboard: IdealVehicle) -> None:
    offboard.health = STREAMING
    for k in range(500):  # 10 s; the heading turns 1 mrad per message
        offboard.commander.offboard_setpoint(OffboardSetpoint(pos_ned_m=(10.0, 0.0, -5.0), yaw_rad=k * 1e-3))
        offboard.step()
    assert offboard.pos_ned_m == pytest.approx([10.0, 0.0, -5.0], abs=1e-6)


def test_a_far_target_moving_a_little_is_flown_to_without_stopping(offboard: IdealVehicle) -> None:
    n = len(offboard.log)
    offboard.health = STREAMING
    for k in range(500):  # the target creeps 1 mm per message while the vehicle flies to it
        offboard.commander.offboard_setpoint(OffboardSetpoint(pos_ned_m=(10.0 + k * 1e-3, 0.0, -5.0)))
        offboard.step()
    speeds = ref_speeds(offboard, n)
    first_stop = np.argmax((speeds[1:] < 1e-9) & (speeds[:-1] > 1e-9)) + 1
    assert offboard.log[n + first_stop][1][0] > 9.0  # it did not stop before arriving
    assert offboard.pos_ned_m == pytest.approx([10.499, 0.0, -5.0], abs=1e-6)
    # and the reference never jolts: its speed changes at most by the acceleration limit per step
    acc_limit = offboard.commander.config.limits().acc_xy_mps2
    assert np.abs(np.diff(speeds)).max() <= acc_limit * 0.02 + 1e-6


def test_velocities_are_limited_to_the_auto_speeds(offboard: IdealVehicle) -> None:
    limits = offboard.commander.config.limits()
    stream(offboard, OffboardSetpoint(vel_ned_mps=(100.0, 0.0, -100.0)), 0.1)
    ref = offboard.commander.reference(offboard.time_us, 0.05, 1)
    vn, _, vd = ref.vel_ned_mps[0]
    assert max(abs(vn) / limits.speed_xy_mps, abs(vd) / limits.speed_up_mps) == pytest.approx(1.0)
    assert abs(vn) <= limits.speed_xy_mps + 1e-9 and abs(vd) <= limits.speed_up_mps + 1e-9
    assert vn == pytest.approx(-vd)  # the direction is kept


def test_a_repeated_position_with_a_velocity_does_not_drift(offboard: IdealVehicle) -> None:
    stream(offboard, OffboardSetpoint(pos_ned_m=(0.5, 0.0, -5.0), vel_ned_mps=(0.5, 0.0, 0.0)), 10.0)
    assert offboard.pos_ned_m[0] == pytest.approx(0.5, abs=0.011)  # one 20 ms step of feed-forward


def test_a_climb_to_a_setpoint_that_fails_is_not_retried(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    vehicle.stuck = True  # the vehicle cannot leave the ground
    stream(vehicle, OffboardSetpoint(pos_ned_m=(0.0, 0.0, -4.0)), 15.0)
    texts = vehicle.texts()
    assert texts.count("Takeoff to 4.0 m") == 1 and "Takeoff failed: still on ground" in texts
    assert not c.armed and "Disarmed (no takeoff)" in vehicle.texts()


def test_a_stream_started_again_after_a_loss_is_followed_anew(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    vehicle.stuck = True
    climb = OffboardSetpoint(pos_ned_m=(0.0, 0.0, -4.0))
    stream(vehicle, climb, 3.0)
    assert "Takeoff failed: still on ground" in vehicle.texts()
    # WHEN the stream stops on the ground (no failsafe there) and then comes back with the same setpoint
    vehicle.health = HEALTHY
    vehicle.run_for(0.2)
    assert "Failsafe: offboard setpoints lost, holding" not in vehicle.texts() and c.mode == modes.OFFBOARD
    vehicle.stuck = False
    stream(vehicle, climb, 4.0)
    # THEN it is a new stream: its climb is flown
    assert vehicle.texts().count("Takeoff to 4.0 m") == 2 and vehicle.height_m == pytest.approx(4.0)


def test_nav_takeoff_is_not_undone_by_the_streams_ground_setpoint(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    stream(vehicle, OffboardSetpoint(pos_ned_m=(0.0, 0.0, 0.0)), 0.5)
    # WHEN a takeoff is commanded while the ground-level setpoint keeps coming (MAVSDK's last one)
    assert c.takeoff(5.0).accepted
    stream(vehicle, OffboardSetpoint(pos_ned_m=(0.0, 0.0, 0.0)), 8.0)
    # THEN the vehicle climbs and stays up; a new setpoint is followed
    assert vehicle.height_m == pytest.approx(5.0) and c.armed
    stream(vehicle, OffboardSetpoint(pos_ned_m=(0.0, 0.0, -5.5)), 1.0)
    assert vehicle.height_m == pytest.approx(5.5)


def test_a_heading_alone_turns_without_stopping_a_goto(offboard: IdealVehicle) -> None:
    c = offboard.commander
    stream(offboard, OffboardSetpoint(pos_ned_m=(10.0, 0.0, -5.0)), 2.0)
    speed_mps = float(np.linalg.norm(offboard.vel_ned_mps))
    assert speed_mps > 1.0
    stream(offboard, OffboardSetpoint(yaw_rad=0.5), 0.04)
    assert np.linalg.norm(offboard.vel_ned_mps) == pytest.approx(speed_mps, abs=0.1)
    assert c.reference(offboard.time_us, 0.05, 1).yaw_rad[0] == pytest.approx(0.5)


def test_stream_lost_during_a_climb_to_a_setpoint_holds(vehicle: IdealVehicle) -> None:
    c = vehicle.commander
    c.set_mode(*modes.OFFBOARD)
    c.arm()
    stream(vehicle, OffboardSetpoint(pos_ned_m=(0.0, 0.0, -8.0)), 0.06)
    assert c.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND and c.motors_engaged  # spinning up
    vehicle.health = HEALTHY  # the stream stops before the vehicle has lifted off
    vehicle.run_for(8.0)
    assert c.mode == modes.LOITER and "Failsafe: offboard setpoints lost, holding" in vehicle.texts()
    assert vehicle.height_m < 8.0 - 1e-3
