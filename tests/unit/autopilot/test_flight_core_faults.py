"""No stalls in the flight core: a frame that raises is answered with the failsafe's motors and the next
frame runs; frames that keep failing in the air end the flight; a restarted plant leaves the vehicle
disarmed, its estimator and commander new, and ready to fly again.

The fault is injected with a test double installed through :meth:`FlightCore.controller` (the vehicle
level of the flying controller raises at one chosen frame): nothing in the product knows it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.flight import FAILING_FRAMES_TERMINATE_US, FlightCore
from autopilot.navigation.events import ArmedChanged, Event, FrameFailed, StatusText
from autopilot.topics import (
    AttitudeThrustSetpoint,
    EstimatedState,
    ImuSample,
    MissionItem,
    TorqueThrustSetpoint,
)
from flightkit.airframe import load_airframe
from flightkit.transport import mavlink
from tests.unit.autopilot.test_flight_core import FRAME_US, HOME, _defaults, _run_at_rest

ALIGNED_FRAMES = 2500  # 10 s at rest: aligned, origin fixed, pre-arm checks pass


class FailsAt:
    """A vehicle-level controller that raises at the frames of ``fail_us`` and otherwise flies the one
    it wraps."""

    def __init__(self, inner, fail_us: set[int]) -> None:  # noqa: ANN001 - any VehicleController
        self.inner = inner
        self.fail_us = fail_us

    def update(self, state: EstimatedState, setpoint: AttitudeThrustSetpoint) -> TorqueThrustSetpoint:
        if state.time_us in self.fail_us:
            raise ZeroDivisionError("injected")
        return self.inner.update(state, setpoint)

    def reset(self, state: EstimatedState, last: TorqueThrustSetpoint | None) -> None:
        self.inner.reset(state, last)


def _core(events: list[Event]) -> FlightCore:
    core = FlightCore(_defaults(), load_airframe())
    core.on_events = events.extend
    _run_at_rest(core, 0, ALIGNED_FRAMES)
    return core


def _flying(events: list[Event]) -> FlightCore:
    """An aligned core 1 s into a takeoff (motors engaged)."""
    core = _core(events)
    assert core.commander.arm().accepted and core.commander.takeoff(5.0).accepted
    _run_at_rest(core, ALIGNED_FRAMES * FRAME_US, 250)
    return core


def _fail(core: FlightCore, fail_us: set[int]) -> None:
    mpc = core.controller("mpc")
    mpc.vehicle = FailsAt(mpc.vehicle, fail_us)


@pytest.fixture
def events() -> list[Event]:
    return []


def test_an_exception_in_one_frame_costs_that_frame_only(events: list[Event]) -> None:
    # GIVEN two cores flying the same takeoff on the same sensors, one of them failing at one frame
    core, twin = _flying(events), _flying([])
    start_us = (ALIGNED_FRAMES + 250) * FRAME_US
    fail_us = start_us + 10 * FRAME_US
    _fail(core, {fail_us})
    # WHEN both fly on for 2 s
    motors, twin_motors = _run_at_rest(core, start_us, 500), _run_at_rest(twin, start_us, 500)
    # THEN the failing frame was answered with the frame before's motors, still armed, and counted
    failed = 10
    assert motors[:failed] == twin_motors[:failed]
    assert motors[failed] == motors[failed - 1]
    assert core.record.frame_errors == 1 and core.commander.armed
    # AND the operator was told once, naming the fault
    told = [e for e in events if isinstance(e, FrameFailed)]
    where = "ZeroDivisionError in test_flight_core_faults.py:update"
    assert [e.text for e in told] == [f"frame failed, motors held: {where}"]
    # AND the next frame ran: the controller flew it, and the flight went on as the twin's
    assert motors[failed + 1] != motors[failed]
    assert np.max(np.abs(np.array(motors[failed + 1:]) - np.array(twin_motors[failed + 1:]))) < 0.01
    assert all(math.isfinite(c) for m in motors for c in m)


def test_frames_failing_in_the_air_for_0_2_s_end_the_flight(events: list[Event]) -> None:
    # GIVEN a core in the air whose vehicle level fails every frame from now on
    core = _flying(events)
    start_us = (ALIGNED_FRAMES + 250) * FRAME_US
    frames = FAILING_FRAMES_TERMINATE_US // FRAME_US
    _fail(core, {start_us + k * FRAME_US for k in range(2 * frames)})
    motors = _run_at_rest(core, start_us, 2 * frames)
    # THEN the last motors were held for 0.2 s, then the flight was terminated: disarmed, motors off
    assert motors[:frames] == [motors[0]] * frames and min(motors[0]) > 0.1
    assert motors[frames:] == [(0.0, 0.0, 0.0, 0.0)] * frames
    assert not core.commander.armed
    texts = [e.text for e in events if isinstance(e, StatusText)]
    assert "Failsafe: frames failing for 200 ms, flight termination" in texts
    assert "Disarmed (flight termination)" in texts
    assert ArmedChanged(False) in events


def test_a_failing_frame_answers_idle_when_armed_on_the_ground_and_off_when_disarmed(
    events: list[Event],
) -> None:
    # GIVEN an aligned core on the ground; WHEN a frame's IMU sample is malformed (two accelerometer
    # axes: the estimator raises) THEN the frame is answered off while disarmed, idle while armed
    core = _core(events)
    t_us = ALIGNED_FRAMES * FRAME_US
    assert core.on_imu_frame(ImuSample(t_us, np.zeros(2), np.zeros(3)), None, None) == ((0.0,) * 4, False)
    assert core.commander.arm().accepted
    idle = _defaults()["MOT_CMD_MIN"]
    t_us += FRAME_US
    assert core.on_imu_frame(ImuSample(t_us, np.zeros(2), np.zeros(3)), None, None) == ((idle,) * 4, True)
    assert core.record.frame_errors == 2
    assert [e.text.split(":")[0] for e in events if isinstance(e, FrameFailed)] == [
        "frame failed, motors off", "frame failed, motors at idle",
    ]
    # AND the next frames run as usual
    assert _run_at_rest(core, t_us + FRAME_US, 5) == [(idle,) * 4] * 5
    assert core.record.frame_errors == 2


def test_a_plant_restart_disarms_and_the_vehicle_is_ready_to_fly_again(events: list[Event]) -> None:
    # GIVEN a core flying, with a mission stored
    core = _flying(events)
    mission = [MissionItem(0, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                           (0.0, 0.0, 0.0, math.nan), HOME[0], HOME[1], 5.0, True)]
    core.commander.set_mission(mission)
    events.clear()
    # WHEN the plant restarts
    core.restart(_defaults())
    # THEN the vehicle is disarmed, its estimate and home gone, the operator told
    record = core.record
    assert not core.commander.armed and record.motors == (0.0, 0.0, 0.0, 0.0)
    assert record.time_us == 0 and not record.estimate.state.valid
    assert core.commander.home is None and core.commander.origin is None
    assert ArmedChanged(False) in events
    texts = [e.text for e in events if isinstance(e, StatusText)]
    assert texts[-2:] == ["Disarmed (plant restarted)", "Plant restarted: estimator and commander reset"]
    # AND the mission is still there
    assert core.commander.mission_state == mavlink.MISSION_STATE_NOT_STARTED
    # WHEN the new plant's frames come from time 0 THEN frames run (the estimator takes them) and after
    # the alignment the vehicle arms and takes off again
    motors = _run_at_rest(core, 0, ALIGNED_FRAMES)
    assert motors[-1] == (0.0, 0.0, 0.0, 0.0) and core.record.estimate.state.valid
    assert core.commander.prearm_ok, core.commander.prearm_reasons
    assert core.commander.home is not None
    assert core.commander.arm().accepted and core.commander.takeoff(5.0).accepted
    motors = _run_at_rest(core, ALIGNED_FRAMES * FRAME_US, 250)
    airframe = load_airframe()
    assert min(motors[-1]) > 0.9 * airframe.hover_rotor_speed_radps / airframe.rotor_speed_max_radps
