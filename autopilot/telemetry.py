"""Telemetry: the messages ground stations read, built from the flight core's newest
:class:`autopilot.records.FlightRecord` (and the commander's state) on request of the stream
scheduler (rates in simulated time, shared/CONTRACT.md "Telemetry").

``time_boot_ms`` is simulated time since the plant started (the same zero as HIL ``time_usec``), so
every stream and the relayed truth share one clock.

SYS_STATUS and BATTERY_STATUS carry the plant's pack (from BATTERY_STATUS on the HIL link) with the
charge state the autopilot's thresholds give it (BAT_LOW_THR ...); without a pack reporting,
SYS_STATUS says "unknown" (voltage UINT16_MAX, current and remaining -1) and BATTERY_STATUS is not sent.

ACTUATOR_OUTPUT_STATUS carries the four motor commands as they went to the plant (normalised 0…1,
rotor speed ``c · ω_max``, floats: SERVO_OUTPUT_RAW's whole microseconds are a thousandth of the range),
and DEBUG_FLOAT_ARRAY ``CTRL_U`` the flying controller's own command u1 (N), u2..u4 (N m) of eq (10),
what the allocator was given (NaN while no controller flies), at the same instants, so that a ground
station can set the wrench the motors produce (eq (10) of the commands) beside the one asked for.
DEBUG_FLOAT_ARRAY ``MPC_SOLVES`` carries every step of the online solvers (the MPCs, the LQR): the
kinds of constraint active, solve time and iterations, and whether the fallback flew it, in the
encoding of :mod:`flightkit.solves`; each tick sends the steps since the last one.
A broken estimate (NaN or infinite) never stops a stream: float fields carry NaN (MAVLink's "unknown"),
integer fields the type's maximum (:mod:`flightkit.mavfields`: INT32_MAX lat/lon/alt, INT16_MAX
speeds and VFR_HUD heading, UINT16_MAX ``hdg``, throttle and PWM), and a negative variance an
accuracy of NaN.

NAMED_VALUE_INT carries the solvers' health counters the way PX4 exposes custom debug values:
``MPC_FAIL`` (QPs not solved to tolerance) and ``MPC_FALLBK`` (steps a fallback flew instead of the
solver), both totals over every registered controller since the autopilot started, also across the
rebuilds of the controllers a parameter change causes.
"""

from __future__ import annotations

import math

from autopilot.flight import FlightCore
from autopilot.navigation.battery import BatteryWarning
from autopilot.records import FlightRecord
from autopilot.services.links import LinkSet
from autopilot.services.streams import MessageBuilder, StreamScheduler
from autopilot.topics import BatterySample
from flightkit import solves
from flightkit.frames import euler_from_quat
from flightkit.home import home_position_message
from flightkit.mavfields import UINT16_MAX, int16, int32, uint16
from flightkit.transport import mavlink

M = mavlink

_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
)
_CONTROL = (
    M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
)
_BATTERY = M.MAV_SYS_STATUS_SENSOR_BATTERY
_CELL_FIELDS = 10
_POSITION_TARGET_MASK = M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
_ATTITUDE_TARGET_MASK = 0  # body rates, thrust and attitude all given
_PWM_MIN_US, _PWM_MAX_US = 1000, 2000
_MOTORS = 4
_ACTUATOR_FIELDS = 32  # ACTUATOR_OUTPUT_STATUS.actuator
_DEBUG_ARRAY_FIELDS = 58  # DEBUG_FLOAT_ARRAY.data
CONTROL_WRENCH_ARRAY = ("CTRL_U", 1)
"""DEBUG_FLOAT_ARRAY name and array_id of the controller's own u1..u4 (data[0..3])."""
MPC_SOLVE_FAILURES_NAME = "MPC_FAIL"
MPC_FALLBACKS_NAME = "MPC_FALLBK"


class Telemetry:
    """Builders of every telemetry stream, reading one :class:`FlightCore`."""

    def __init__(self, core: FlightCore, links: LinkSet) -> None:
        self.core = core
        self.links = links
        self.truth: M.MAVLink_hil_state_quaternion_message | None = None

    def register(self, streams: StreamScheduler) -> None:
        """Add every stream at its contract rate (Hz, simulated time)."""
        table: list[tuple[int, MessageBuilder, float]] = [
            (M.MAVLINK_MSG_ID_SYS_STATUS, self.sys_status, 1.0),
            (M.MAVLINK_MSG_ID_BATTERY_STATUS, self.battery_status, 1.0),
            (M.MAVLINK_MSG_ID_FENCE_STATUS, self.fence_status, 1.0),
            (M.MAVLINK_MSG_ID_ATTITUDE, self.attitude, 20.0),
            (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, self.local_position_ned, 10.0),
            (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, self.global_position_int, 10.0),
            (M.MAVLINK_MSG_ID_GPS_RAW_INT, self.gps_raw_int, 5.0),
            (M.MAVLINK_MSG_ID_VFR_HUD, self.vfr_hud, 4.0),
            (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, self.extended_sys_state, 2.0),
            (M.MAVLINK_MSG_ID_HOME_POSITION, self.home_position, 0.5),
            (M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, self.gps_global_origin, 0.0),
            (M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, self.estimator_status, 1.0),
            (M.MAVLINK_MSG_ID_ATTITUDE_TARGET, self.attitude_target, 20.0),
            (M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, self.position_target_local_ned, 10.0),
            (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, self.servo_output_raw, 10.0),
            (M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, self.actuator_output_status, 20.0),
            (M.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, self.debug_float_arrays, 20.0),
            (M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, self.relayed_truth, 25.0),
            (M.MAVLINK_MSG_ID_NAMED_VALUE_INT, self.mpc_counters, 1.0),
        ]
        for msg_id, builder, rate_hz in table:
            streams.add(msg_id, builder, rate_hz)

    @property
    def _record(self) -> FlightRecord:
        return self.core.record

    @property
    def _time_boot_ms(self) -> int:
        return max(self._record.estimate.state.time_us, 0) // 1000

    def sys_status(self) -> M.MAVLink_sys_status_message:
        """Sensors present / enabled / healthy, the pre-arm bit, and errors: ``errors_comm`` the
        malformed datagrams, ``errors_count1`` the messages signing refused, ``errors_count2`` the
        flight core's failed frames."""
        record = self._record
        health = record.health
        healthy = 0
        if record.estimate.validity.imu_ok:
            healthy |= M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        if health.sensors_present:
            healthy |= M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        if health.gps_fix_ok:
            healthy |= M.MAV_SYS_STATUS_SENSOR_GPS
        if health.ekf_healthy:
            healthy |= _CONTROL
        present = _SENSORS | _CONTROL | M.MAV_SYS_STATUS_PREARM_CHECK
        if self.core.commander.prearm_ok:
            healthy |= M.MAV_SYS_STATUS_PREARM_CHECK
        voltage_mv, current_ca, remaining_pct = UINT16_MAX, -1, -1
        battery = record.battery
        if battery is not None:
            present |= _BATTERY
            if self.core.commander.battery_warning < BatteryWarning.CRITICAL:
                healthy |= _BATTERY
            voltage_mv, current_ca, remaining_pct = _battery_numbers(battery)
        stats = self.links.stats
        return M.MAVLink_sys_status_message(
            present, present, healthy, 0, voltage_mv, current_ca, remaining_pct,
            min(int(stats.drop_rate * 10000), 10000), min(stats.malformed_dropped, 65535),
            min(stats.signing_rejected, 65535), min(record.frame_errors, 65535), 0, 0,
        )

    def battery_status(self) -> M.MAVLink_battery_status_message | None:
        """The pack: voltage (as the plant reported its cells), current, consumed charge, charge left
        and the charge state of the autopilot's thresholds; None while no pack reports."""
        battery = self._record.battery
        if battery is None:
            return None
        voltage_mv, current_ca, remaining_pct = _battery_numbers(battery)
        cells = max(battery.cells, 1)
        cell_mv = min(65534, round(voltage_mv / cells))
        voltages = [cell_mv] * cells + [UINT16_MAX] * (_CELL_FIELDS - cells)
        consumed = round(battery.consumed_mah) if math.isfinite(battery.consumed_mah) else -1
        return M.MAVLink_battery_status_message(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767, voltages, current_ca, consumed, -1,
            remaining_pct, 0, self.core.commander.battery_warning.charge_state, [0, 0, 0, 0],
            M.MAV_BATTERY_MODE_UNKNOWN, 0,
        )

    def fence_status(self) -> M.MAVLink_fence_status_message | None:
        """Whether the geofence is breached now, the breaches so far, the latest one's type and time
        (ms of vehicle time); None while no geofence is active."""
        status = self.core.commander.fence_status
        if status is None:
            return None
        return M.MAVLink_fence_status_message(
            int(status.breached), min(status.breach_count, 65535), status.breach_type,
            status.breach_time_us // 1000, M.FENCE_MITIGATE_UNKNOWN,
        )

    def attitude(self) -> M.MAVLink_attitude_message:
        """Estimated Euler angles (rad) and body rates (rad/s)."""
        s = self._record.estimate.state
        roll, pitch, yaw = euler_from_quat(s.quat_wxyz)
        w = s.rates_frd_rps
        return M.MAVLink_attitude_message(self._time_boot_ms, roll, pitch, yaw, w[0], w[1], w[2])

    def local_position_ned(self) -> M.MAVLink_local_position_ned_message:
        """Estimated NED position (m) and velocity (m/s) around the local origin (where the estimator
        started; home is at HOME_POSITION's x/y/z in this frame)."""
        s = self._record.estimate.state
        p, v = s.pos_ned_m, s.vel_ned_mps
        return M.MAVLink_local_position_ned_message(self._time_boot_ms, p[0], p[1], p[2], v[0], v[1], v[2])

    def global_position_int(self) -> M.MAVLink_global_position_int_message | None:
        """Estimated position as lat/lon degE7, alt mm AMSL and above home, velocity cm/s."""
        commander = self.core.commander
        origin, home = commander.origin, commander.home
        if origin is None or home is None:
            return None
        s = self._record.estimate.state
        here = origin.geodetic_of(s.pos_ned_m)
        v = s.vel_ned_mps
        yaw_deg = math.degrees(euler_from_quat(s.quat_wxyz)[2]) % 360.0
        return M.MAVLink_global_position_int_message(
            self._time_boot_ms, int32(here.lat_deg * 1e7), int32(here.lon_deg * 1e7),
            int32(here.alt_m * 1000), int32(home.height_above_m(float(s.pos_ned_m[2])) * 1000),
            int16(v[0] * 100), int16(v[1] * 100), int16(v[2] * 100), uint16(yaw_deg * 100),
        )

    def gps_raw_int(self) -> M.MAVLink_gps_raw_int_message | None:
        """The last GPS fix as the receiver gave it."""
        gps = self._record.gps
        if gps is None:
            return None
        vn, ve = float(gps.vel_ned_mps[0]), float(gps.vel_ned_mps[1])
        cog_cdeg = round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)
        return M.MAVLink_gps_raw_int_message(
            gps.time_us, gps.fix_type, round(gps.lat_deg * 1e7), round(gps.lon_deg * 1e7),
            round(gps.alt_m * 1000),
            round(gps.eph_m * 100), round(gps.epv_m * 100), round(math.hypot(vn, ve) * 100), cog_cdeg,
            gps.satellites,
        )

    def vfr_hud(self) -> M.MAVLink_vfr_hud_message:
        """Speeds (m/s), heading (deg), throttle (%), altitude AMSL (m), climb (m/s)."""
        record = self._record
        s = record.estimate.state
        v = s.vel_ned_mps
        ground_speed = math.hypot(v[0], v[1])
        heading = int16(math.degrees(euler_from_quat(s.quat_wxyz)[2]) % 360.0)
        throttle = uint16(100 * sum(record.motors) / 4)
        origin = self.core.commander.origin
        alt_amsl = (origin.alt_m if origin else 0.0) - float(s.pos_ned_m[2])
        return M.MAVLink_vfr_hud_message(ground_speed, ground_speed, heading, throttle, alt_amsl, -v[2])

    def extended_sys_state(self) -> M.MAVLink_extended_sys_state_message:
        """Landed state (MAV_LANDED_STATE)."""
        landed_state = self.core.commander.landed_state
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed_state)

    def home_position(self) -> M.MAVLink_home_position_message | None:
        """Home: geodetic and x/y/z in the local frame; None until the estimate first has a position."""
        home = self.core.commander.home
        return None if home is None else home_position_message(home, self._record.estimate.state.time_us)

    def gps_global_origin(self) -> M.MAVLink_gps_global_origin_message | None:
        """The local frame's origin (where the estimator started, not home), on request only; None
        before the first GPS fixes."""
        origin = self.core.commander.origin
        if origin is None:
            return None
        return M.MAVLink_gps_global_origin_message(
            round(origin.lat_deg * 1e7), round(origin.lon_deg * 1e7), round(origin.alt_m * 1000),
            self._record.estimate.state.time_us,
        )

    def estimator_status(self) -> M.MAVLink_estimator_status_message:
        """ESTIMATOR_STATUS (as PX4): innovation test ratios and the position accuracy (1 σ, m) the
        filter reports: horizontally √(P_NN + P_EE), vertically √P_DD."""
        report = self.core.estimator_report()
        health, var = report.health, report.pos_var_ned_m2
        flags = M.ESTIMATOR_ATTITUDE if health.attitude_valid else 0
        if health.velocity_valid:
            flags |= M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT
        if health.position_valid:
            flags |= M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_POS_VERT_ABS

        def ratio(value: float) -> float:
            return value if math.isfinite(value) else 0.0

        def sigma(variance: float) -> float:  # NaN for a negative (broken) variance, not a ValueError
            return math.sqrt(variance) if variance >= 0.0 else math.nan

        return M.MAVLink_estimator_status_message(
            report.time_us, flags, ratio(health.gps_vel.test_ratio),
            ratio(health.gps_pos.test_ratio),
            ratio(health.baro.test_ratio), ratio(health.mag.test_ratio), 0.0, 0.0,
            sigma(var[0] + var[1]), sigma(var[2]),
        )

    def attitude_target(self) -> M.MAVLink_attitude_target_message | None:
        """The controller output: desired attitude, body rates (rad/s), thrust (0…1 of max)."""
        record = self._record
        att, rate = record.attitude_sp, record.rate_sp
        if att is None or rate is None:
            return None
        w = rate.rates_frd_rps
        return M.MAVLink_attitude_target_message(
            self._time_boot_ms, _ATTITUDE_TARGET_MASK, [float(x) for x in att.quat_wxyz], w[0], w[1], w[2],
            record.thrust_frac,
        )

    def position_target_local_ned(self) -> M.MAVLink_position_target_local_ned_message | None:
        """The reference now: NED position, velocity, acceleration, yaw."""
        ref = self._record.reference
        if ref is None:
            return None
        p, v, a = ref.pos_ned_m[0], ref.vel_ned_mps[0], ref.acc_ned_mps2[0]
        return M.MAVLink_position_target_local_ned_message(
            self._time_boot_ms, M.MAV_FRAME_LOCAL_NED, _POSITION_TARGET_MASK,
            p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], float(ref.yaw_rad[0]), 0.0,
        )

    def servo_output_raw(self) -> M.MAVLink_servo_output_raw_message:
        """Motor commands as PWM µs (1000 = 0, 2000 = full rotor speed)."""
        record = self._record
        pwm = [uint16(_PWM_MIN_US + c * (_PWM_MAX_US - _PWM_MIN_US)) for c in record.motors]
        return M.MAVLink_servo_output_raw_message(record.estimate.state.time_us, 0, *pwm, 0, 0, 0, 0)

    def actuator_output_status(self) -> M.MAVLink_actuator_output_status_message:
        """The motor commands c (0…1, rotor speed c · ω_max) of motors 1–4 in ``actuator[0..3]``."""
        record = self._record
        values = [float(c) for c in record.motors] + [0.0] * (_ACTUATOR_FIELDS - _MOTORS)
        return M.MAVLink_actuator_output_status_message(record.time_us, (1 << _MOTORS) - 1, values)

    def debug_float_arrays(self) -> list[M.MAVLink_debug_float_array_message]:
        """Every DEBUG_FLOAT_ARRAY of the tick: ``CTRL_U`` (:meth:`control_wrench`), then ``MPC_SOLVES``
        with the solver steps since the last tick (none: none of it)."""
        reports, first_index = self.core.take_solves()
        return [self.control_wrench(), *solves.encode(reports, first_index)]

    def control_wrench(self) -> M.MAVLink_debug_float_array_message:
        """DEBUG_FLOAT_ARRAY ``CTRL_U``: the controller's own command u1 (N) and u2..u4 (N m, body FRD)
        of eq (10) in ``data[0..3]``, NaN while no controller flies."""
        record = self._record
        torque = record.torque_sp
        u = [math.nan] * 4
        if torque is not None:
            u = [float(torque.thrust_n), *(float(v) for v in torque.torque_frd_nm[:3])]
        name, array_id = CONTROL_WRENCH_ARRAY
        data = u + [0.0] * (_DEBUG_ARRAY_FIELDS - len(u))
        return M.MAVLink_debug_float_array_message(record.time_us, name.encode(), array_id, data)

    def relayed_truth(self) -> M.MAVLink_hil_state_quaternion_message | None:
        """The plant's newest ground truth, passed on unchanged (never used by the estimator)."""
        return self.truth

    def mpc_counters(self) -> list[M.MAVLink_named_value_int_message]:
        """NAMED_VALUE_INT ``MPC_FAIL`` and ``MPC_FALLBK``: solves failed and fallback steps, totals over
        every controller since start (a rebuilt controller carries its counts on)."""
        diagnostics = self._record.diagnostics
        failures = sum(d.solver.failures for d in diagnostics if d.solver is not None)
        fallbacks = sum(d.fallbacks for d in diagnostics)
        totals = ((MPC_SOLVE_FAILURES_NAME, failures), (MPC_FALLBACKS_NAME, fallbacks))
        return [M.MAVLink_named_value_int_message(self._time_boot_ms, name.encode(), n) for name, n in totals]


def _battery_numbers(battery: BatterySample) -> tuple[int, int, int]:
    """(voltage mV, current cA, remaining %) as SYS_STATUS and BATTERY_STATUS carry them (-1: unknown)."""
    current_ca = round(battery.current_a * 100) if math.isfinite(battery.current_a) else -1
    remaining_pct = round(battery.remaining_frac * 100) if battery.remaining_frac is not None else -1
    return min(round(battery.voltage_v * 1000), 65534), current_ca, remaining_pct
