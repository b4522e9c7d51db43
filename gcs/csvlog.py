"""``telemetry.csv``: one time series on simulated time, resampled at a fixed rate (zero-order hold).

Truth comes from the relayed HIL_STATE_QUATERNION, its position around the true takeoff point (the
truth at the latest arming; before the first arming, where the vehicle first stood), the estimate from
LOCAL_POSITION_NED + ATTITUDE and the reference from POSITION_TARGET_LOCAL_NED, their positions around
home (HOME_POSITION's x/y/z in the vehicle's local frame; NaN before the first HOME_POSITION), so that
"5 m up" reads the same in all three. ``home_error_*``: HOME_POSITION (its latitude, longitude and
altitude) minus the true takeoff point, NED; an estimate minus the truth in the vehicle's own frame is
``est − truth + home_error``. ``path_origin_*``: where the home the mission's items were placed around
lies around home (horizontal, m; 0 until told, see :meth:`TelemetryCsv.set_path_origin`): home moves at
arming, the uploaded path does not, so the estimate's distance from the path is measured from there. The
controller output from ATTITUDE_TARGET, the motors from SERVO_OUTPUT_RAW (PWM µs) and
ACTUATOR_OUTPUT_STATUS (``motor*_cmd``: the commands as the plant got them, 0…1 of the rotor speed),
the controller's own u1..u4 of eq (10) from DEBUG_FLOAT_ARRAY ``CTRL_U``, armed / mode / mission
item / landed state / flight phase from HEARTBEAT, MISSION_CURRENT and EXTENDED_SYS_STATE, the MPC's
solve failures and fallbacks (totals since the autopilot started) from NAMED_VALUE_INT ``MPC_FAIL`` and
``MPC_FALLBK`` (NaN until the first one), and the online solvers' steps heard in DEBUG_FLOAT_ARRAY
``MPC_SOLVES`` so far (:data:`gcs.solve_stats.SOLVE_COLUMNS`: shares of steps with each kind of
constraint active, without an answer, solve time p50 / p99; NaN until the first step).

The clock is the newest ``time_usec`` (HIL_STATE_QUATERNION) or ``time_boot_ms`` (the autopilot's
messages) seen; both count simulated time from the start of the simulation. Each row holds the latest
value of every column at its tick, and, for truth, estimated position, estimated attitude and the
reference, the simulated time that value was sampled at (``*_time_s``): the streams run at 25, 10, 20
and 10 Hz, so a row's values can be up to 100 ms apart; comparisons between them (estimate against
truth) use these times, not the row's.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightkit import solves
from flightkit.frames import euler_from_quat
from flightkit.home import GeodeticPoint, Home, home_from_message
from flightkit.transport import mavlink
from gcs.client.errors import enum_name
from gcs.client.modes import FlightMode
from gcs.solve_stats import SOLVE_COLUMNS, FlightSolves

AXES = ("n", "e", "d")
STATE_COLUMNS = (
    *(f"{{}}_{a}_m" for a in AXES),
    *(f"{{}}_v{a}_mps" for a in AXES),
    "{}_roll_rad",
    "{}_pitch_rad",
    "{}_yaw_rad",
    "{}_p_radps",
    "{}_q_radps",
    "{}_r_radps",
)
TEXT_COLUMNS = ("landed_state", "mode", "phase")
HOME_ERROR_COLUMNS = tuple(f"home_error_{a}_m" for a in AXES)
"""HOME_POSITION minus the true takeoff point, NED (m)."""
MOTOR_COMMAND_COLUMNS = tuple(f"motor{i}_cmd" for i in range(1, 5))
"""Motor commands 1–4 (0…1, rotor speed c · ω_max), from ACTUATOR_OUTPUT_STATUS."""
CONTROL_WRENCH_COLUMNS = ("ctrl_u1_n", "ctrl_u2_nm", "ctrl_u3_nm", "ctrl_u4_nm")
"""The controller's own command: thrust (N), roll, pitch, yaw torques (N m, body FRD), from CTRL_U."""
CONTROL_WRENCH_ARRAY = "CTRL_U"
"""The DEBUG_FLOAT_ARRAY name that carries them (data[0..3])."""
PATH_ORIGIN_COLUMNS = ("path_origin_n_m", "path_origin_e_m")
"""The mission's home (the one its items were placed around) minus HOME_POSITION, north and east (m)."""
NAMED_COUNTER_COLUMNS = {"MPC_FAIL": "mpc_solve_failures", "MPC_FALLBK": "mpc_fallbacks"}
"""NAMED_VALUE_INT name -> the column holding its latest value."""
SAMPLE_TIME_COLUMNS = ("truth_time_s", "est_pos_time_s", "est_att_time_s", "ref_time_s")
"""Simulated time (s) of the HIL_STATE_QUATERNION, LOCAL_POSITION_NED, ATTITUDE and
POSITION_TARGET_LOCAL_NED whose values a row holds."""
COLUMNS = (
    "time_s",
    *SAMPLE_TIME_COLUMNS,
    *(c.format("truth") for c in STATE_COLUMNS),
    *(c.format("est") for c in STATE_COLUMNS),
    *(f"ref_{a}_m" for a in AXES),
    *(f"ref_v{a}_mps" for a in AXES),
    "ref_yaw_rad",
    "sp_p_radps",
    "sp_q_radps",
    "sp_r_radps",
    "sp_thrust_norm",
    *HOME_ERROR_COLUMNS,
    *PATH_ORIGIN_COLUMNS,
    *(f"motor{i}_pwm_us" for i in range(1, 5)),
    *MOTOR_COMMAND_COLUMNS,
    *CONTROL_WRENCH_COLUMNS,
    "armed",
    "mission_seq",
    *NAMED_COUNTER_COLUMNS.values(),
    *SOLVE_COLUMNS,
    *TEXT_COLUMNS,
)
DEFAULT_RATE_HZ = 20.0
MAX_GAP_US = 5_000_000  # a longer forward jump of the clock (a restart) is not filled with rows
FLUSH_PERIOD_S = 1.0
_NAN = math.nan


class TelemetryCsv:
    """A message listener that writes ``telemetry.csv`` as the flight goes.

    ``phases`` names the flight phase of each mission item (e.g. ``takeoff``, ``leg1``, ``land``);
    before the first arming the phase is ``ground``, after a disarm ``landed``.
    """

    def __init__(self, path: Path, phases: Sequence[str] = (), rate_hz: float = DEFAULT_RATE_HZ) -> None:
        self.path = path
        self.phases = list(phases)
        self.rows = 0
        self._period_us = round(1e6 / rate_hz)
        self._values: dict[str, object] = dict.fromkeys(COLUMNS, _NAN)
        self._values.update(armed=0, mission_seq=-1, landed_state="", mode="", phase="ground")
        self._values.update(dict.fromkeys(PATH_ORIGIN_COLUMNS, 0.0))
        self._home: Home | None = None
        self._mission_home: Home | None = None
        self._solves = FlightSolves()
        self._takeoff: GeodeticPoint | None = None  # the true takeoff point
        self._truth: GeodeticPoint | None = None  # the newest true position
        self._sysid: int | None = None
        self._was_armed = False
        self._now_us: int | None = None
        self._next_tick_us = 0
        self._file = open(path, "w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COLUMNS)
        self._last_flush_s = time.monotonic()
        self._handlers = {
            "HIL_STATE_QUATERNION": self._on_truth,
            "LOCAL_POSITION_NED": self._on_local_position,
            "ATTITUDE": self._on_attitude,
            "POSITION_TARGET_LOCAL_NED": self._on_reference,
            "ATTITUDE_TARGET": self._on_attitude_target,
            "SERVO_OUTPUT_RAW": self._on_servo,
            "ACTUATOR_OUTPUT_STATUS": self._on_actuator_output,
            "DEBUG_FLOAT_ARRAY": self._on_debug_float_array,
            "HEARTBEAT": self._on_heartbeat,
            "MISSION_CURRENT": self._on_mission_current,
            "EXTENDED_SYS_STATE": self._on_extended_sys_state,
            "HOME_POSITION": self._on_home,
            "NAMED_VALUE_INT": self._on_named_value_int,
        }

    def write(self, msg: mavlink.MAVLink_message) -> None:
        """Take one received message (messages of other systems than the first vehicle's are ignored)."""
        handler = self._handlers.get(msg.get_type())
        if handler is None or self._file.closed:
            return
        if self._sysid is None and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            self._sysid = msg.get_srcSystem()
        if self._sysid is not None and msg.get_srcSystem() != self._sysid:
            return
        handler(msg)

    def set_path_origin(self, mission_home: Home) -> None:
        """The home (HOME_POSITION, with its local x/y) the mission's items were placed around."""
        self._mission_home = mission_home
        self._update_path_origin()

    def close(self) -> None:
        """Flush and close."""
        self._file.close()

    def _advance(self, time_us: int) -> None:
        """Emit every tick before ``time_us`` with the values held so far."""
        if self._now_us is None or time_us - self._now_us > MAX_GAP_US:
            self._next_tick_us = -(-time_us // self._period_us) * self._period_us
        if self._now_us is not None and time_us <= self._now_us:
            return
        self._now_us = time_us
        values = self._values
        while self._next_tick_us < time_us:
            values["time_s"] = self._next_tick_us / 1e6
            self._csv.writerow([_format(values[c]) for c in COLUMNS])
            self.rows += 1
            self._next_tick_us += self._period_us
        now_s = time.monotonic()
        if now_s - self._last_flush_s >= FLUSH_PERIOD_S:
            self._file.flush()
            self._last_flush_s = now_s

    def _set_state(self, prefix: str, values: Sequence[float], first: int) -> None:
        for name, value in zip(STATE_COLUMNS[first:], values, strict=False):
            self._values[name.format(prefix)] = value

    def _on_truth(self, msg: mavlink.MAVLink_message) -> None:
        self._advance(msg.time_usec)
        self._values["truth_time_s"] = msg.time_usec / 1e6
        self._truth = GeodeticPoint(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3)
        if self._takeoff is None:
            self._set_takeoff(self._truth)
        assert self._takeoff is not None
        pos = self._takeoff.ned_of(*self._truth.astuple())
        self._set_state("truth", (float(pos[0]), float(pos[1]), float(pos[2])), 0)
        roll, pitch, yaw = euler_from_quat(msg.attitude_quaternion)
        state = (msg.vx / 100, msg.vy / 100, msg.vz / 100, roll, pitch, yaw)
        self._set_state("truth", (*state, msg.rollspeed, msg.pitchspeed, msg.yawspeed), 3)

    def _on_local_position(self, msg: mavlink.MAVLink_message) -> None:
        self._advance(msg.time_boot_ms * 1000)
        self._values["est_pos_time_s"] = msg.time_boot_ms / 1e3
        north, east, down = self._around_home(msg.x, msg.y, msg.z)
        self._set_state("est", (north, east, down, msg.vx, msg.vy, msg.vz), 0)

    def _on_attitude(self, msg: mavlink.MAVLink_message) -> None:
        self._advance(msg.time_boot_ms * 1000)
        self._values["est_att_time_s"] = msg.time_boot_ms / 1e3
        angles = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        self._set_state("est", angles, 6)

    def _on_reference(self, msg: mavlink.MAVLink_message) -> None:
        self._advance(msg.time_boot_ms * 1000)
        self._values["ref_time_s"] = msg.time_boot_ms / 1e3
        mask = msg.type_mask
        north, east, down = self._around_home(msg.x, msg.y, msg.z)
        fields = (("ref_n_m", north), ("ref_e_m", east), ("ref_d_m", down))
        fields += (("ref_vn_mps", msg.vx), ("ref_ve_mps", msg.vy), ("ref_vd_mps", msg.vz))
        for bit, (name, value) in enumerate(fields):
            self._values[name] = _NAN if mask & (1 << bit) else value
        yaw_ignored = mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        self._values["ref_yaw_rad"] = _NAN if yaw_ignored else msg.yaw

    def _on_attitude_target(self, msg: mavlink.MAVLink_message) -> None:
        self._advance(msg.time_boot_ms * 1000)
        mask = msg.type_mask
        rates = (("sp_p_radps", msg.body_roll_rate), ("sp_q_radps", msg.body_pitch_rate))
        for bit, (name, value) in enumerate((*rates, ("sp_r_radps", msg.body_yaw_rate))):
            self._values[name] = _NAN if mask & (1 << bit) else value
        thrust_ignored = mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
        self._values["sp_thrust_norm"] = _NAN if thrust_ignored else msg.thrust

    def _on_servo(self, msg: mavlink.MAVLink_message) -> None:
        for i in range(1, 5):
            self._values[f"motor{i}_pwm_us"] = getattr(msg, f"servo{i}_raw")

    def _on_actuator_output(self, msg: mavlink.MAVLink_message) -> None:
        for name, value in zip(MOTOR_COMMAND_COLUMNS, msg.actuator, strict=False):
            self._values[name] = value

    def _on_debug_float_array(self, msg: mavlink.MAVLink_message) -> None:
        """``CTRL_U`` (the controller's own u1..u4) or ``MPC_SOLVES`` (the solvers' steps)."""
        if msg.name == CONTROL_WRENCH_ARRAY:
            for name, value in zip(CONTROL_WRENCH_COLUMNS, msg.data, strict=False):
                self._values[name] = value
            return
        batch = solves.decode(msg)
        if batch is not None:
            self._solves.take(batch)
            self._values.update(self._solves.columns())

    def _on_heartbeat(self, msg: mavlink.MAVLink_message) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS:
            return
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if armed and not self._values["armed"] and self._truth is not None:
            self._set_takeoff(self._truth)  # the true takeoff point: where the vehicle stands at arming
        self._was_armed |= armed
        self._values["armed"] = int(armed)
        self._values["mode"] = str(FlightMode.from_custom_mode(msg.custom_mode))
        self._update_phase()

    def _on_mission_current(self, msg: mavlink.MAVLink_message) -> None:
        self._values["mission_seq"] = msg.seq
        self._update_phase()

    def _on_extended_sys_state(self, msg: mavlink.MAVLink_message) -> None:
        name = enum_name("MAV_LANDED_STATE", msg.landed_state)
        self._values["landed_state"] = name.removeprefix("MAV_LANDED_STATE_")

    def _on_named_value_int(self, msg: mavlink.MAVLink_message) -> None:
        column = NAMED_COUNTER_COLUMNS.get(msg.name)
        if column is not None:
            self._advance(msg.time_boot_ms * 1000)
            self._values[column] = msg.value

    def _on_home(self, msg: mavlink.MAVLink_message) -> None:
        self._home = home_from_message(msg)
        self._update_home_error()
        self._update_path_origin()

    def _update_path_origin(self) -> None:
        home, mission_home = self._home, self._mission_home
        if home is None or mission_home is None:
            return
        self._values["path_origin_n_m"] = mission_home.north_m - home.north_m
        self._values["path_origin_e_m"] = mission_home.east_m - home.east_m

    def _set_takeoff(self, point: GeodeticPoint) -> None:
        self._takeoff = point
        self._update_home_error()

    def _update_home_error(self) -> None:
        if self._home is None or self._takeoff is None:
            return
        error = self._takeoff.ned_of(*self._home.point.astuple())
        for name, value in zip(HOME_ERROR_COLUMNS, error, strict=True):
            self._values[name] = float(value)

    def _around_home(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        """A local NED position (m) around home; NaN before the first HOME_POSITION."""
        home = self._home
        if home is None:
            return (_NAN, _NAN, _NAN)
        return (north_m - home.north_m, east_m - home.east_m, down_m - home.down_m)

    def _update_phase(self) -> None:
        seq = int(self._values["mission_seq"])  # type: ignore[call-overload]
        if not self._values["armed"]:
            phase = "landed" if self._was_armed else "ground"
        elif 0 <= seq < len(self.phases):
            phase = self.phases[seq]
        else:
            phase = "flight"
        self._values["phase"] = phase


def _format(value: object) -> str:
    if isinstance(value, float):
        return "nan" if value != value else f"{value:.6g}"
    return str(value)


@dataclass
class FlightLog:
    """A ``telemetry.csv`` read back: numeric columns as float arrays, text columns as str arrays."""

    columns: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["time_s"])

    @property
    def time_s(self) -> np.ndarray:
        """Simulated time of each row (s)."""
        return self.columns["time_s"]

    def truth_pos(self) -> np.ndarray:
        """True position, (n, 3) NED (m)."""
        return np.column_stack([self[f"truth_{a}_m"] for a in AXES])

    def est_pos(self) -> np.ndarray:
        """Estimated position, (n, 3) NED (m)."""
        return np.column_stack([self[f"est_{a}_m"] for a in AXES])

    def motor_commands(self) -> np.ndarray:
        """Motor commands 1–4, (n, 4), 0…1 of the rotor speed."""
        return np.column_stack([self[c] for c in MOTOR_COMMAND_COLUMNS])

    def control_wrench(self) -> np.ndarray:
        """The controller's own u1 (N), u2..u4 (N m), (n, 4); NaN while no controller flies."""
        return np.column_stack([self[c] for c in CONTROL_WRENCH_COLUMNS])

    def ref_pos(self) -> np.ndarray:
        """Reference position, (n, 3) NED (m)."""
        return np.column_stack([self[f"ref_{a}_m"] for a in AXES])

    def sample_rows(self, time_column: str) -> tuple[np.ndarray, np.ndarray]:
        """The rows where a new sample of one message first appears, and its sample times (s).

        ``time_column`` is one of :data:`SAMPLE_TIME_COLUMNS`. Each message is then counted once, at
        the time it was sampled, however many rows held it. A log without that column (written before
        it existed, or built by hand) has every row count as a sample taken at the row's time.
        """
        stamps = self.columns[time_column]
        if not np.isfinite(stamps).any():
            return np.arange(len(self)), self.time_s.copy()
        finite = np.isfinite(stamps)
        new = finite & np.concatenate(([True], stamps[1:] != stamps[:-1]))
        rows = np.nonzero(new)[0]
        return rows, stamps[rows]


def read_flight_csv(path: Path) -> FlightLog:
    """Read a ``telemetry.csv``; unknown columns are kept, missing ones are NaN / empty, a last row cut
    short (a run killed while writing) is left out. ValueError names what else is wrong."""
    text = path.read_text()
    header, *rows = list(csv.reader(io.StringIO(text, newline=""))) or [[]]
    if "time_s" not in header:
        raise ValueError("no time_s column (not a fly-square telemetry.csv)")
    if rows and not text.endswith("\n"):
        rows.pop()  # every row ends with a newline: this one was cut off
    for number, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise ValueError(f"line {number} has {len(row)} fields, the header {len(header)}")
    data = list(zip(*rows, strict=True)) if rows else [() for _ in header]
    columns: dict[str, np.ndarray] = {}
    for name, values in zip(header, data, strict=True):
        try:
            columns[name] = np.array(values, dtype=str if name in TEXT_COLUMNS else float)
        except ValueError as exc:
            raise ValueError(f"column {name}: {exc}") from None
    for name in COLUMNS:
        if name not in columns:
            columns[name] = np.full(len(rows), "") if name in TEXT_COLUMNS else np.full(len(rows), np.nan)
    return FlightLog(columns)
