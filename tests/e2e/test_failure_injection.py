"""Each injectable failure in flight on the real stack (MAV_CMD_INJECT_FAILURE with SYS_FAILURE_EN 1):
what the vehicle does is what a PX4 user expects, seen on the relayed truth and the vehicle's texts.

GIVEN the vehicle hovering 5 m above home, WHEN a failure is injected, THEN:

- motor 1 off (in the plant, forwarded over the HIL link): this "+" airframe at thrust-to-weight 2
  keeps roll and pitch on three motors (the opposite one all but off) but not yaw: it spins up, the
  heading fusion fails, the EKF failsafe lands it, it disarms on the ground (its tilt peaks near
  FD_FAIL_R: in some runs the failure detector terminates it on the way down);
- motor 1 degraded to 70 % thrust: it flies on, holding position;
- GPS off: the estimator loses its position aiding, the EKF failsafe lands it, it disarms on the ground;
- magnetometer garbage: the heading fusion rejects it, the EKF failsafe lands it;
- barometer stuck: not detected; it flies on, level, while its height estimate drifts by metres;
- gyro stuck: the rate loop is blind, the vehicle tumbles, the attitude failure detector terminates
  it (motors off, disarmed).

And with SYS_FAILURE_EN 0 nothing is injected: the command is denied with the reason.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from flightkit.frames import euler_from_quat
from flightkit.transport import mavlink
from gcs.client import MissionItem, Vehicle, connect
from gcs.client.errors import CommandDeniedError
from gcs.client.statustext import joined_texts
from gcs.client.telemetry import Home
from launcher.stack import Stack
from tests.e2e.live import first, leftover_processes, truth_ned_m

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(240)]
STEP_S = 60.0
UNIT, TYPE = mavlink.FAILURE_UNIT_SENSOR_GPS, mavlink.FAILURE_TYPE_OFF


@dataclass
class Outcome:
    """What was heard after the injection, until the vehicle disarmed or ``watch_s`` passed."""

    texts: list[str] = field(default_factory=list)
    truth_ned_m: list[np.ndarray] = field(default_factory=list)
    tilt_deg: list[float] = field(default_factory=list)
    armed: bool = True
    disarmed_after_s: float | None = None  # vehicle s from the injection


async def hover(vehicle: Vehicle) -> None:
    home: Home = await first(vehicle.telemetry.home(), lambda h: True, STEP_S, "home")
    await first(vehicle.telemetry.health(), lambda h: h.prearm_ok, STEP_S, "pre-arm checks passed")
    takeoff = MissionItem.at(mavlink.MAV_CMD_NAV_TAKEOFF, home.lat_deg, home.lon_deg, 5.0)
    await vehicle.mission.upload([takeoff])
    await vehicle.commands.arm()
    await vehicle.commands.start_mission()
    await first(
        vehicle.telemetry.mission_progress(), lambda p: p.state == mavlink.MISSION_STATE_COMPLETE,
        STEP_S, "the takeoff to complete",
    )


async def inject_and_watch(
    vehicle: Vehicle, params: tuple[float, float, float, float], watch_s: float
) -> Outcome:
    """Inject, then listen for ``watch_s`` seconds of vehicle time (the relayed truth's clock), or
    until one vehicle second after the disarm."""
    out = Outcome()
    raw: list[mavlink.MAVLink_message] = []
    with vehicle.connection.subscribe("STATUSTEXT", "HEARTBEAT", "HIL_STATE_QUATERNION") as inbox:
        start_s = now_s = vehicle.connection.latest["HIL_STATE_QUATERNION"].time_usec * 1e-6
        await vehicle.commands.send_long(mavlink.MAV_CMD_INJECT_FAILURE, *params)
        end_s = start_s + watch_s
        while now_s < end_s:
            msg = await inbox.get(STEP_S)
            kind = msg.get_type()
            if kind == "STATUSTEXT":
                raw.append(msg)
            elif kind == "HIL_STATE_QUATERNION":
                now_s = msg.time_usec * 1e-6
                out.truth_ned_m.append(truth_ned_m(msg))
                roll, pitch, _ = euler_from_quat(np.array(msg.attitude_quaternion))
                out.tilt_deg.append(math.degrees(max(abs(roll), abs(pitch))))
            elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                if out.armed and not armed:
                    out.disarmed_after_s = now_s - start_s
                    end_s = min(end_s, now_s + 1.0)  # one more second for the texts
                out.armed = armed
    out.texts = [text for _, text in joined_texts(raw)]
    return out


def fly(tmp_path: Path, params: tuple[float, float, float, float], watch_s: float) -> Outcome:
    async def scenario() -> Outcome:
        async with Stack(tmp_path, speed=0) as stack, connect(stack.gcs_url, timeout_s=30) as vehicle:
            with pytest.raises(CommandDeniedError) as denied:
                await vehicle.commands.send_long(mavlink.MAV_CMD_INJECT_FAILURE, UNIT, TYPE)
            assert denied.value.result == mavlink.MAV_RESULT_DENIED
            assert "SYS_FAILURE_EN" in (denied.value.reason or "")
            await vehicle.params.set("SYS_FAILURE_EN", 1)
            await hover(vehicle)
            return await inject_and_watch(vehicle, params, watch_s)

    outcome = asyncio.run(scenario())
    assert leftover_processes(tmp_path) == []
    return outcome


M = mavlink


def comes_down_and_disarms(out: Outcome, first_text: str, within_s: float) -> None:
    """The failsafe named ``first_text`` (its start) took the vehicle down: disarmed on the ground."""
    assert any(t.startswith(first_text) for t in out.texts), out.texts
    assert not out.armed and out.disarmed_after_s is not None and out.disarmed_after_s < within_s
    drop_m = out.truth_ned_m[-1][2] - out.truth_ned_m[0][2]
    assert drop_m == pytest.approx(5.17, abs=0.3), drop_m  # from 5 m above the ground to the ground


def flies_on(out: Outcome, max_drift_m: float) -> None:
    """Still armed, holding where it was to within ``max_drift_m``, level."""
    assert out.armed and out.disarmed_after_s is None, out.texts
    drift = out.truth_ned_m[-1] - out.truth_ned_m[0]
    assert np.linalg.norm(drift) < max_drift_m, drift
    assert max(out.tilt_deg) < 15.0


def test_motor_off_brings_the_vehicle_down_in_a_yaw_spin(tmp_path: Path) -> None:
    # a "+" quadrotor at thrust-to-weight 2 keeps roll and pitch with three motors (the opposite one
    # all but off), not yaw: it spins up, the heading fusion fails, the EKF failsafe lands it; the tilt
    # peaks near FD_FAIL_R (56-79 deg measured), so the failure detector may end it first
    out = fly(tmp_path, (M.FAILURE_UNIT_SYSTEM_MOTOR, M.FAILURE_TYPE_OFF, 1, 0), 30.0)
    assert "Failure injected: motor 1 off" in out.texts
    ended_by = ("Failsafe: EKF unhealthy, landing", "Failsafe: attitude failure")  # whichever comes first
    assert any(t.startswith(ended_by) for t in out.texts), out.texts
    assert not out.armed and out.disarmed_after_s is not None and out.disarmed_after_s < 25.0
    drop_m = out.truth_ned_m[-1][2] - out.truth_ned_m[0][2]
    assert drop_m == pytest.approx(5.17, abs=0.3), drop_m  # on the ground


def test_a_degraded_motor_flies_on(tmp_path: Path) -> None:
    flies_on(fly(tmp_path, (M.FAILURE_UNIT_SYSTEM_MOTOR, M.FAILURE_TYPE_WRONG, 1, 0.7), 15.0), 0.5)


def test_gps_off_lands_on_the_ekf_failsafe(tmp_path: Path) -> None:
    out = fly(tmp_path, (M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_TYPE_OFF, 0, 0), 30.0)
    comes_down_and_disarms(out, "Failsafe: EKF unhealthy, landing", 20.0)


def test_garbage_from_the_magnetometer_lands_on_the_ekf_failsafe(tmp_path: Path) -> None:
    out = fly(tmp_path, (M.FAILURE_UNIT_SENSOR_MAG, M.FAILURE_TYPE_GARBAGE, 0, 0), 30.0)
    comes_down_and_disarms(out, "Failsafe: EKF unhealthy, landing", 25.0)


def test_a_stuck_barometer_is_flown_on_undetected(tmp_path: Path) -> None:
    # not detected: the height estimate drifts (measured: 1.2 m up in one run, 3.6 m down in another,
    # in 25 s, depending on when it sticks); the vehicle stays in the air, level and armed
    out = fly(tmp_path, (M.FAILURE_UNIT_SENSOR_BARO, M.FAILURE_TYPE_STUCK, 0, 0), 25.0)
    assert out.armed and out.disarmed_after_s is None, out.texts
    heights = [-p[2] for p in out.truth_ned_m]  # above the ground at the plant's home, m
    assert min(heights) > 0.5 and max(out.tilt_deg) < 15.0


def test_a_stuck_gyro_tumbles_and_the_failure_detector_terminates(tmp_path: Path) -> None:
    out = fly(tmp_path, (M.FAILURE_UNIT_SENSOR_GYRO, M.FAILURE_TYPE_STUCK, 0, 0), 20.0)
    terminated = [t for t in out.texts if t.startswith("Failsafe: attitude failure (")]
    assert terminated and terminated[0].endswith("terminating"), out.texts
    assert "Disarmed (flight termination)" in out.texts
    assert not out.armed and out.disarmed_after_s is not None and out.disarmed_after_s < 10.0
