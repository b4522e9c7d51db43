"""A synthetic square flight as the autopilot's telemetry messages, for logging, metric and plot tests.

Kinematics only (no plant): the altitude follows a second-order step, the horizontal position follows
the square reference through a first-order lag, attitude is the tilt that acceleration needs. The
messages are packed by a "vehicle" (sysid 1) and decoded as a link decodes them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flightkit.airframe import load_airframe
from flightkit.frames import GRAVITY_MPS2, ned_to_geodetic, quat_from_euler
from flightkit.mixer import Mixer
from flightkit.transport import mavlink
from gcs.csvlog import TelemetryCsv
from gcs.flight import EXIT_OK, Outcome
from gcs.fly_square import SquareOptions, write_results
from gcs.square import PHASES

HOME = (47.397742, 8.545594, 488.0)
RATE_HZ = 50.0
T_ARM_S = 1.0
T_LIFT_S = 1.5
CLIMB_S = 7.0
DYNAMICS = {"mpc": (1.6, 0.85, 0.45), "pid": (1.25, 0.55, 0.8)}  # omega_n (rad/s), zeta, xy lag (s)


def _step(t: np.ndarray, omega: float, zeta: float) -> np.ndarray:
    """Unit step response of a second-order system (zeta < 1)."""
    wd = omega * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    return np.where(t > 0, y, 0.0)


def square_reference(
    t: np.ndarray, t0: float, side_m: float, speed_mps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Reference north/east along the square at ``speed_mps`` from ``t0``, and the leg index (0…4)."""
    s = np.clip((t - t0) * speed_mps, 0.0, 4 * side_m)
    leg = np.minimum((s // side_m).astype(int), 3)
    u = s - leg * side_m
    corners = np.array([[0.0, 0.0], [side_m, 0.0], [side_m, side_m], [0.0, side_m], [0.0, 0.0]])
    direction = corners[leg + 1] - corners[leg]
    ne = corners[leg] + direction / side_m * u[:, None]
    leg = np.where(s >= 4 * side_m, 4, leg)
    return ne, leg


def _lag(x: np.ndarray, tau_s: float, dt: float) -> np.ndarray:
    out = np.empty_like(x)
    out[0] = x[0]
    a = dt / (tau_s + dt)
    for i in range(1, len(x)):
        out[i] = out[i - 1] + a * (x[i] - out[i - 1])
    return out


def flight_messages(
    controller: str = "mpc", side_m: float = 10.0, alt_m: float = 5.0, speed_mps: float = 2.0, seed: int = 0
) -> list[mavlink.MAVLink_message]:
    """The telemetry of one synthetic square flight, in time order."""
    rng = np.random.default_rng(seed)
    omega, zeta, lag_s = DYNAMICS[controller]
    dt = 1 / RATE_HZ
    t_legs = T_LIFT_S + CLIMB_S
    t_square_end = t_legs + 4 * side_m / speed_mps + 3 * lag_s
    t_land_end = t_square_end + alt_m / 1.0
    t = np.arange(0.0, t_land_end + 2.0, dt)
    ref_ne, leg = square_reference(t, t_legs, side_m, speed_mps)
    ne = np.column_stack([_lag(ref_ne[:, 0], lag_s, dt), _lag(ref_ne[:, 1], lag_s, dt)])
    ref_alt = np.where(t < T_LIFT_S, 0.0, alt_m)
    alt = alt_m * _step(t - T_LIFT_S, omega, zeta)
    descending = t > t_square_end
    ref_alt = np.where(descending, np.maximum(alt_m - (t - t_square_end), 0.0), ref_alt)
    alt = np.where(descending, np.maximum(alt_m - (t - t_square_end) * 1.0, 0.0), alt)
    pos = np.column_stack([ne, -alt])
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    pitch = -np.arctan2(acc[:, 0], GRAVITY_MPS2)
    roll = np.arctan2(acc[:, 1], GRAVITY_MPS2)
    yaw = 0.01 * np.sin(0.3 * t)
    rates = np.gradient(np.column_stack([roll, pitch, yaw]), dt, axis=0)
    thrust = np.clip(0.5 * (1 - acc[:, 2] / GRAVITY_MPS2), 0, 1)
    armed = (t >= T_ARM_S) & (t <= t_land_end + 0.5)
    seq = np.select([t < t_legs, leg < 4, t <= t_square_end], [0, leg + 2, 5], 6)
    est_bias = np.array([0.05, -0.04, 0.08])

    # motor commands around hover (0.7) with the roll/pitch the attitude needs; the controller asked for
    # 2 % more than eq (10) of them gives (its command and the motors differ, as at a saturation)
    tilt = np.column_stack([pitch, -roll, -pitch, roll])
    motor_cmd = np.clip(0.7 + 0.5 * (thrust[:, None] - 0.5) + 0.05 * tilt, 0.0, 1.0)
    commanded = 1.02 * Mixer(load_airframe()).wrench_of_commands(motor_cmd)
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    decoder = mavlink.MAVLink(None)
    out: list[mavlink.MAVLink_message] = []

    def emit(msg: mavlink.MAVLink_message) -> None:
        out.append(decoder.parse_buffer(msg.pack(sender))[0])

    home_e7 = (round(HOME[0] * 1e7), round(HOME[1] * 1e7), round(HOME[2] * 1000))
    emit(mavlink.MAVLink_home_position_message(*home_e7, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0))
    ref_mask = 0b0000_1100_0000  # position and velocity given, acceleration ignored
    last_seq = -1
    for i, ti in enumerate(t):
        ms = round(ti * 1000)
        if i % 50 == 0:  # 1 Hz MPC counters: one fallback every 10 s, no solve failure
            emit(mavlink.MAVLink_named_value_int_message(ms, b"MPC_FAIL", 0))
            emit(mavlink.MAVLink_named_value_int_message(ms, b"MPC_FALLBK", i // 500))
        if i % 50 == 0 or seq[i] != last_seq:
            mode = 4 << 16 | 4 << 24 if armed[i] else 4 << 16 | 3 << 24
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed[i] else 0
            emit(mavlink.MAVLink_heartbeat_message(2, 0, base, mode, 4, 3))
            emit(mavlink.MAVLink_mission_current_message(int(seq[i]), 7, 3, 0))
            emit(mavlink.MAVLink_extended_sys_state_message(0, 2 if alt[i] > 0.05 else 1))
            last_seq = seq[i]
        if i % 2 == 0:  # 25 Hz truth
            lat, lon, amsl = ned_to_geodetic(pos[i], *HOME)
            q = quat_from_euler(roll[i], pitch[i], yaw[i])
            geo = (round(lat * 1e7), round(lon * 1e7), round(amsl * 1000))
            vel_cm = [round(v * 100) for v in vel[i]]
            emit(
                mavlink.MAVLink_hil_state_quaternion_message(
                    round(ti * 1e6), q, *rates[i], *geo, *vel_cm, *[0] * 5
                )
            )
        if i % 5 == 0:  # 10 Hz estimate, reference, motors
            est = pos[i] + est_bias + rng.normal(0, 0.02, 3)
            emit(mavlink.MAVLink_local_position_ned_message(ms, *est, *vel[i]))
            ref = (ref_ne[i, 0], ref_ne[i, 1], -ref_alt[i])
            emit(mavlink.MAVLink_position_target_local_ned_message(ms, 1, ref_mask, *ref, *vel[i], *[0] * 5))
            mix = (20 * pitch[i], -20 * roll[i], -20 * pitch[i], 20 * roll[i])
            pwm = [round(1000 + 1000 * thrust[i] + d) for d in mix]
            emit(mavlink.MAVLink_servo_output_raw_message(round(ti * 1e6), 0, *pwm, *([0] * 4)))
        if i % 2 == 1:  # 25 Hz attitude and controller output
            att = (roll[i], pitch[i], yaw[i]) + rng.normal(0, 0.002, 3)
            emit(mavlink.MAVLink_attitude_message(ms, *att, *rates[i]))
            rates_sp = rates[i] * 1.2
            emit(mavlink.MAVLink_attitude_target_message(ms, 0b1000_0000, [1, 0, 0, 0], *rates_sp, thrust[i]))
            cmds = [*motor_cmd[i], *[0.0] * 28]
            emit(mavlink.MAVLink_actuator_output_status_message(round(ti * 1e6), 0b1111, cmds))
            u = [*commanded[i], *[0.0] * 54] if armed[i] else [np.nan] * 4 + [0.0] * 54
            emit(mavlink.MAVLink_debug_float_array_message(round(ti * 1e6), b"CTRL_U", 1, u))
    return out


def write_run(folder: Path, controller: str) -> Path:
    """A fly-square run folder (telemetry.csv, summary.json, plots) of the synthetic flight."""
    folder.mkdir(parents=True, exist_ok=True)
    csv_log = TelemetryCsv(folder / "telemetry.csv", PHASES)
    for msg in flight_messages(controller):
        csv_log.write(msg)
    csv_log.close()
    opts = SquareOptions("udpin:127.0.0.1:14550", 10.0, 5.0, 2.0, controller, folder, 300.0, seed=0)
    outcome = Outcome(EXIT_OK, "success", "mission complete, landed and disarmed")
    write_results(opts, {"controller": controller, "autopilot_sw": None}, outcome, "2025-01-01T00:00:00", 4.0)
    return folder
