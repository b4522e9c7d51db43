"""telemetry.csv: one clock on simulated time, latest value of each column, truth around the true
takeoff point, estimate and reference around home."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flightkit.frames import ned_to_geodetic
from flightkit.home import GeodeticPoint, Home, home_position_message
from flightkit.solves import SolveReport, encode
from flightkit.transport import mavlink
from gcs.csvlog import COLUMNS, TelemetryCsv, read_flight_csv
from gcs.metrics import flight_metrics
from gcs.square import PHASES
from tests.unit.gcs.gcs_synthetic import HOME, flight_messages

SENDER = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def received(msg: mavlink.MAVLink_message, sender: mavlink.MAVLink = SENDER) -> mavlink.MAVLink_message:
    return mavlink.MAVLink(None).parse_buffer(msg.pack(sender))[0]


def heartbeat(armed: bool) -> mavlink.MAVLink_message:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return mavlink.MAVLink_heartbeat_message(2, 0, base, 4 << 16 | 4 << 24, 4, 3)


def home_at_origin() -> mavlink.MAVLink_message:
    """HOME_POSITION at the local origin (the estimate's and reference's columns are around home)."""
    return received(home_position_message(Home(*HOME), 0))


def write(path: Path, messages: list[mavlink.MAVLink_message]) -> TelemetryCsv:
    log = TelemetryCsv(path, PHASES)
    for msg in messages:
        log.write(msg)
    log.close()
    return log


def test_rows_hold_the_latest_value_at_each_20_hz_tick(tmp_path: Path) -> None:
    # GIVEN estimates at 0, 120, 260 and 400 ms with north 0, 1, 2, 3 m
    stamps = ((0, 0.0), (120, 1.0), (260, 2.0), (400, 3.0))
    msgs = [received(heartbeat(False)), home_at_origin()]
    msgs += [received(mavlink.MAVLink_local_position_ned_message(ms, n, 0, 0, 0, 0, 0)) for ms, n in stamps]
    # WHEN they are logged
    write(tmp_path / "t.csv", msgs)
    log = read_flight_csv(tmp_path / "t.csv")
    # THEN every tick before the newest stamp holds the value that was current then
    assert log.time_s == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35])
    assert list(log["est_n_m"]) == [0, 0, 0, 1, 1, 1, 2, 2]
    assert list(log["mode"]) == ["AUTO.MISSION"] * 8
    assert list(log["phase"]) == ["ground"] * 8


def test_synthetic_flight_is_logged_with_truth_around_home_and_the_flight_phases(tmp_path: Path) -> None:
    msgs = flight_messages("pid")
    written = write(tmp_path / "telemetry.csv", msgs)
    log = read_flight_csv(tmp_path / "telemetry.csv")
    assert list(log.columns) == list(COLUMNS)
    assert written.rows == len(log) > 600
    assert np.diff(log.time_s) == pytest.approx(0.05)
    # truth position comes back from lat/lon/alt around HOME_POSITION to within the 1e-7° quantisation
    on_ticks = [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION" and m.time_usec % 200_000 == 0]
    truth = on_ticks[len(on_ticks) // 2]  # mid-square
    row = int(np.argmin(np.abs(log.time_s - truth.time_usec / 1e6)))
    lat, lon, _ = ned_to_geodetic(np.array([log["truth_n_m"][row], log["truth_e_m"][row], 0.0]), *HOME)
    assert (lat, lon) == pytest.approx((truth.lat / 1e7, truth.lon / 1e7), abs=2e-7)
    assert -log["truth_d_m"][row] == pytest.approx(truth.alt / 1e3 - HOME[2], abs=1e-3)
    phases = [p for i, p in enumerate(log["phase"]) if i == 0 or p != log["phase"][i - 1]]
    assert phases == ["ground", "takeoff", "leg1", "leg2", "leg3", "leg4", "land", "landed"]
    assert np.nanmax(log["motor1_pwm_us"]) > 1000 and np.isfinite(log["sp_thrust_norm"]).any()


def test_messages_from_another_system_are_ignored(tmp_path: Path) -> None:
    other = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    msgs = [received(heartbeat(False)), received(heartbeat(True), other)]
    msgs += [received(mavlink.MAVLink_local_position_ned_message(ms, 0, 0, 0, 0, 0, 0)) for ms in (0, 200)]
    write(tmp_path / "t.csv", msgs)
    assert set(read_flight_csv(tmp_path / "t.csv")["armed"]) == {0.0}


def test_each_row_carries_the_sample_time_of_the_values_it_holds(tmp_path: Path) -> None:
    # GIVEN an estimate at 120 ms, an attitude at 130 ms and a reference at 140 ms, then a later message
    msgs = [received(heartbeat(False)), home_at_origin()]
    msgs.append(received(mavlink.MAVLink_local_position_ned_message(120, 1.0, 0, 0, 0, 0, 0)))
    msgs.append(received(mavlink.MAVLink_attitude_message(130, 0.1, 0, 0, 0, 0, 0)))
    msgs.append(received(mavlink.MAVLink_position_target_local_ned_message(140, 1, 0, 2.0, 0, 0, *[0] * 8)))
    msgs.append(received(mavlink.MAVLink_local_position_ned_message(300, 3.0, 0, 0, 0, 0, 0)))
    # WHEN they are logged
    write(tmp_path / "t.csv", msgs)
    log = read_flight_csv(tmp_path / "t.csv")
    # THEN the 150 ms row holds the values with their own times, not the row's
    row = int(np.argmin(np.abs(log.time_s - 0.15)))
    assert log.time_s[row] == pytest.approx(0.15)
    assert log["est_pos_time_s"][row] == pytest.approx(0.12)
    assert log["est_att_time_s"][row] == pytest.approx(0.13)
    assert log["ref_time_s"][row] == pytest.approx(0.14)
    assert np.isnan(log["truth_time_s"][row])
    # and each message counts once, at its own time
    rows, times = log.sample_rows("est_pos_time_s")
    assert times == pytest.approx([0.12]) and list(log["est_n_m"][rows]) == [1.0]


def test_mpc_counters_hold_their_latest_value_and_other_named_values_are_ignored(tmp_path: Path) -> None:
    # GIVEN the MPC counters at 1 and 2 s, and another NAMED_VALUE_INT
    msgs = [received(heartbeat(False))]
    msgs += [received(mavlink.MAVLink_local_position_ned_message(ms, 0, 0, 0, 0, 0, 0)) for ms in (0, 500)]
    for ms, fails, fallbacks in ((1000, 0, 2), (2000, 1, 5)):
        msgs.append(received(mavlink.MAVLink_named_value_int_message(ms, b"MPC_FAIL", fails)))
        msgs.append(received(mavlink.MAVLink_named_value_int_message(ms, b"MPC_FALLBK", fallbacks)))
    msgs.append(received(mavlink.MAVLink_named_value_int_message(2500, b"OTHER", 99)))
    msgs.append(received(mavlink.MAVLink_local_position_ned_message(3000, 0, 0, 0, 0, 0, 0)))
    # WHEN they are logged
    write(tmp_path / "t.csv", msgs)
    log = read_flight_csv(tmp_path / "t.csv")
    # THEN the columns are NaN until the first report, then hold the latest totals
    at = {t: int(np.argmin(np.abs(log.time_s - t))) for t in (0.5, 1.5, 2.95)}
    assert np.isnan(log["mpc_solve_failures"][at[0.5]]) and np.isnan(log["mpc_fallbacks"][at[0.5]])
    assert (log["mpc_solve_failures"][at[1.5]], log["mpc_fallbacks"][at[1.5]]) == (0, 2)
    assert (log["mpc_solve_failures"][at[2.95]], log["mpc_fallbacks"][at[2.95]]) == (1, 5)


def test_motor_commands_and_the_controllers_command_are_logged_without_moving_the_clock(
    tmp_path: Path,
) -> None:
    # GIVEN estimates at 0 and 300 ms, and between them the motors and the controller's u1..u4 (stamped
    # later than the next estimate), another DEBUG_FLOAT_ARRAY, and a CTRL_U of NaN (nothing flies)
    def estimate(ms: int) -> mavlink.MAVLink_message:
        return received(mavlink.MAVLink_local_position_ned_message(ms, 0, 0, 0, 0, 0, 0))

    def array(name: bytes, values: list[float]) -> mavlink.MAVLink_message:
        return received(mavlink.MAVLink_debug_float_array_message(900_000, name, 1, [*values, *[0] * 54]))

    commands = [0.7, 0.71, 0.69, 0.72]
    motors = received(mavlink.MAVLink_actuator_output_status_message(900_000, 15, commands + [0] * 28))
    u, other = array(b"CTRL_U", [7.8, 0.01, -0.02, 0.003]), array(b"OTHER", [5.0] * 4)
    off = array(b"CTRL_U", [np.nan] * 4)
    msgs = [received(heartbeat(False)), estimate(0), motors, u, other, estimate(300), off, estimate(400)]
    write(tmp_path / "t.csv", msgs)
    log = read_flight_csv(tmp_path / "t.csv")
    # THEN the rows are the ticks the estimates make, the motors and u held from when they came
    assert log.time_s == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35])
    assert log.motor_commands()[0] == pytest.approx(commands)
    assert log.control_wrench()[0] == pytest.approx([7.8, 0.01, -0.02, 0.003])
    assert np.isnan(log.control_wrench()[-1]).all()  # the controller stopped flying


def truth_at(time_us: int, point: GeodeticPoint) -> mavlink.MAVLink_message:
    lat, lon, alt = round(point.lat_deg * 1e7), round(point.lon_deg * 1e7), round(point.alt_m * 1000)
    return received(
        mavlink.MAVLink_hil_state_quaternion_message(time_us, [1, 0, 0, 0], 0, 0, 0, lat, lon, alt, *[0] * 8)
    )


def test_truth_is_around_the_takeoff_point_the_estimate_around_home_and_home_error_is_logged(
    tmp_path: Path,
) -> None:
    # GIVEN a vehicle standing 0.2 m below where its local origin was put, whose home (estimate at
    # arming) is 0.05 m north of and 0.1 m above where it truly stands
    origin = GeodeticPoint(*HOME)
    ground = origin.geodetic_of((1.0, 0.0, 0.2))
    home = Home.at(origin, (1.05, 0.0, 0.1))
    msgs = [received(heartbeat(False)), received(home_position_message(home, 0)), truth_at(0, ground)]
    msgs += [received(heartbeat(True)), truth_at(100_000, ground)]
    # AND 5 m up: the truth 5 m above the ground, the estimate 5 m above home
    msgs += [truth_at(200_000, origin.geodetic_of((1.0, 0.0, -4.8)))]
    msgs += [received(mavlink.MAVLink_local_position_ned_message(200, 1.05, 0, -4.9, 0, 0, 0))]
    msgs += [truth_at(300_000, origin.geodetic_of((1.0, 0.0, -4.8)))]
    # WHEN it is logged
    write(tmp_path / "t.csv", msgs)
    log = read_flight_csv(tmp_path / "t.csv")
    last = len(log) - 1
    # THEN both read 5 m up, and the home error is home minus the true takeoff point
    assert log["truth_d_m"][last] == pytest.approx(-5.0, abs=2e-3)
    assert (log["est_n_m"][last], log["est_d_m"][last]) == pytest.approx((0.0, -5.0), abs=1e-6)
    error = [log[f"home_error_{a}_m"][last] for a in "ned"]
    assert error == pytest.approx([0.05, 0.0, -0.1], abs=0.01)


def test_the_path_origin_is_the_mission_home_around_the_home_that_moved_at_arming(tmp_path: Path) -> None:
    # GIVEN a mission placed around the home of before arming, and the home set again at arming
    # 0.11 m south and 0.003 m west of it (the vehicle's estimate moved meanwhile)
    origin = GeodeticPoint(*HOME)
    before, at_arming = Home.at(origin, (0.0, 0.0, 0.01)), Home.at(origin, (-0.11, -0.003, 0.03))
    msgs = [received(home_position_message(before, 0)), truth_at(100_000, origin)]
    msgs += [received(home_position_message(at_arming, 0))]
    msgs += [truth_at(200_000, origin), truth_at(300_000, origin)]
    for told in (True, False):
        log = TelemetryCsv(tmp_path / "t.csv", PHASES)
        if told:
            log.set_path_origin(before)
        for msg in msgs:
            log.write(msg)
        log.close()
        table = read_flight_csv(tmp_path / "t.csv")
        last = len(table) - 1
        # THEN the path origin is the mission's home around the new home; 0 if never told
        expected = (0.11, 0.003) if told else (0.0, 0.0)
        assert (table["path_origin_n_m"][last], table["path_origin_e_m"][last]) == pytest.approx(expected)


def test_the_solver_steps_heard_so_far_are_tallied_in_each_row_and_the_last_is_the_flights(
    tmp_path: Path,
) -> None:
    # GIVEN 18 steps of mpc-att with the rate bound active in 6, then a message that never arrived, then
    # 18 more like the first, between estimates at 0.1 and 0.2 s
    steps = [SolveReport(4000 * k, 3, 2e-4, 5, ("rate",) if k % 3 == 0 else (), True) for k in range(18)]
    first, lost, last = (received(m) for m in encode(steps * 3, 0))
    msgs = [received(mavlink.MAVLink_local_position_ned_message(100, 0, 0, 0, 0, 0, 0)), first, last]
    msgs += [received(mavlink.MAVLink_local_position_ned_message(200, 0, 0, 0, 0, 0, 0))]
    msgs += [received(mavlink.MAVLink_local_position_ned_message(300, 0, 0, 0, 0, 0, 0))]
    assert lost.data[1] == 18
    write(tmp_path / "t.csv", msgs)
    log = read_flight_csv(tmp_path / "t.csv")
    last_row = len(log) - 1
    # THEN the last row holds the tally: 36 heard, 18 missed, rate active in a third
    assert (log["mpc_solves"][last_row], log["mpc_solves_missed"][last_row]) == (36, 18)
    assert log["mpc_active_share_rate"][last_row] == pytest.approx(1 / 3)
    assert log["mpc_solve_p99_ms"][last_row] == pytest.approx(0.2)
    # AND the flight's metrics read it
    m = flight_metrics(log, 10.0, 5.0)
    assert (m["mpc_solves"], m["mpc_active_share_rate"], m["mpc_active_share_motor"]) == pytest.approx(
        (36, 1 / 3, 0.0)
    )
