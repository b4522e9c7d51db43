"""The attitude failure detector (FD_FAIL_R / FD_FAIL_P and their trigger times) and the terminate it
leads to, in the pure rules and in the commander."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from autopilot.navigation import modes
from autopilot.navigation.config import DataLinkLossAction
from autopilot.navigation.failsafe import FailsafeAction, FailsafeInputs, FailsafeLatches, evaluate
from autopilot.navigation.failure_detector import AttitudeFailure, FailureDetector, FailureDetectorConfig
from flightkit.frames import quat_from_euler

from .conftest import HEALTHY, IdealVehicle

CONFIG = FailureDetectorConfig()
TILT = math.radians(70.0)


def run(detector: FailureDetector, roll_rad: float, pitch_rad: float, seconds: float, start_s: float = 0.0):
    failure = None
    for k in range(round(seconds / 0.02) + 1):
        failure = detector.update(start_s + 0.02 * k, roll_rad, pitch_rad, CONFIG)
    return failure


def test_a_tilt_beyond_the_limit_for_the_trigger_time_is_a_failure() -> None:
    assert run(FailureDetector(), TILT, 0.0, 0.28) is None  # not yet 0.3 s
    assert run(FailureDetector(), TILT, 0.0, 0.30) == AttitudeFailure("roll", 70.0)
    assert run(FailureDetector(), 0.0, -TILT, 0.30) == AttitudeFailure("pitch", -70.0)
    assert run(FailureDetector(), math.radians(55.0), math.radians(55.0), 5.0) is None  # inside both


def test_the_timer_restarts_when_the_tilt_comes_back_and_a_failure_stays_until_reset() -> None:
    detector = FailureDetector()
    run(detector, TILT, 0.0, 0.2)
    detector.update(0.22, 0.0, 0.0, CONFIG)
    assert run(detector, TILT, 0.0, 0.2, start_s=0.24) is None
    assert run(detector, TILT, 0.0, 0.3, start_s=0.5) is not None
    assert detector.update(1.0, 0.0, 0.0, CONFIG) is not None  # latched
    detector.reset()
    assert detector.failure is None


def test_a_zero_limit_turns_the_axis_off() -> None:
    off = dataclasses.replace(CONFIG, roll_max_deg=0.0)
    detector = FailureDetector()
    assert all(detector.update(0.02 * k, math.pi, 0.0, off) is None for k in range(100))


def test_an_attitude_failure_terminates_before_any_other_rule() -> None:
    inputs = FailsafeInputs(
        dataclasses.replace(HEALTHY, gcs_link_ok=False), in_air=True, mode=modes.LOITER, home_set=True,
        offboard_followed=False, guided_climb=False, datalink_loss_action=DataLinkLossAction.RETURN,
        attitude_failure="roll 95 deg",
    )
    verdict = evaluate(inputs, FailsafeLatches())
    assert [(s.action, s.reason) for s in verdict.steps] == [
        (FailsafeAction.TERMINATE, "Failsafe: attitude failure (roll 95 deg), terminating")
    ]


class Tilted(IdealVehicle):
    """The ideal vehicle, its estimate rolled by ``roll_rad`` (a vehicle on its side)."""

    roll_rad = 0.0

    def state(self):  # type: ignore[no-untyped-def]
        s = super().state()
        s.quat_wxyz = np.array(quat_from_euler(self.roll_rad, 0.0, 0.0))
        return s


def test_a_vehicle_on_its_side_disarms_on_the_ground_and_in_the_air(hovering: IdealVehicle) -> None:
    # in the air
    c = hovering.commander
    tilted = Tilted(c)
    tilted.time_us, tilted.pos_ned_m = hovering.time_us, hovering.pos_ned_m
    tilted.roll_rad = math.radians(100.0)
    tilted.run_until(lambda: not c.armed, timeout_s=1.0)
    assert tilted.t_s - hovering.t_s >= 0.3
    assert any(t.startswith("Failsafe: attitude failure (roll 100 deg)") for t in tilted.texts())
    # on the ground, armed (a vehicle that tipped over at takeoff): the motors do not keep spinning
    tilted.pos_ned_m = np.zeros(3)
    tilted.roll_rad = 0.0
    tilted.run_for(2.0)
    assert c.arm().accepted
    tilted.roll_rad = math.radians(120.0)
    tilted.run_for(0.5)
    assert not c.armed and c.landed_state == 1  # MAV_LANDED_STATE_ON_GROUND
