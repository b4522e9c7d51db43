"""The HIL link to the plant (shared/CONTRACT.md "Plant ⇄ autopilot"): the autopilot's only contact
with the simulator.

It sends HEARTBEAT at 1 Hz (wall clock: the plant starts on the first one), decodes HIL_SENSOR /
HIL_GPS into :mod:`autopilot.topics` samples, hands each IMU frame to the flight core and answers it
with exactly one HIL_ACTUATOR_CONTROLS stamped with the frame's ``time_usec``; only then does the
handler do the frame's remaining work (telemetry), while the plant already computes the next frame.
A re-sent frame (same ``time_usec``) is answered with the same controls and not run again.
HIL_STATE_QUATERNION (truth) is passed on for relaying only; it never reaches the estimator.
BATTERY_STATUS (the plant's pack monitor) becomes a :class:`~autopilot.topics.BatterySample`.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.topics import BaroSample, BatterySample, GpsSample, ImuSample, MagSample
from flightkit.addresses import LinkAddress
from flightkit.frames import geodetic_to_ned
from flightkit.transport import MavlinkUdp, mavlink

log = logging.getLogger("autopilot.hil")

_ACCEL_GYRO_BITS = 0x3F
_MAG_BITS = 0x1C0
_PRESSURE_ALT_BIT = 0x800
_LOCKSTEP_FLAG = 1
_UNUSED_CONTROLS = (0.0,) * 12  # HIL_ACTUATOR_CONTROLS channels 5-16
_CELL_UNUSED = 65535  # BATTERY_STATUS voltages[] of a cell not present
PLANT_SILENT_S = 5  # wall seconds without a frame before the autopilot says it is waiting for the plant
ORIGIN_FIXES = 50
"""3D fixes averaged into the origin (5 s at 10 Hz): one fix would put the whole local frame off by
its noise (0.35 m per axis, 0.8 m vertically); the mean of 50 is off by a seventh of that."""


@dataclass(frozen=True)
class GeodeticOrigin:
    """The local NED origin (home): the mean of the first :data:`ORIGIN_FIXES` 3D GPS fixes."""

    lat_deg: float
    lon_deg: float
    alt_m: float


class FrameHandler(Protocol):
    """What the flight core offers the HIL link."""

    def on_gps(self, gps: GpsSample) -> None:
        """A GPS fix (NED around the origin) arrived; fuse it with the next IMU frame."""

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[tuple[float, float, float, float], bool]:
        """Run one 250 Hz frame; the four normalised motor commands and whether armed."""

    def on_frame_answered(self, time_us: int) -> None:
        """The frame at ``time_us`` is answered: do what the plant need not wait for."""

    def on_battery(self, battery: BatterySample) -> None:
        """The plant's pack reported its numbers."""


class HilLink:
    """Bridge between the plant's UDP socket and a :class:`FrameHandler`."""

    def __init__(
        self,
        sim_address: LinkAddress,
        system_id: int,
        handler: FrameHandler,
        on_truth: Callable[[mavlink.MAVLink_hil_state_quaternion_message], None],
        on_origin: Callable[[GeodeticOrigin], None],
    ) -> None:
        self.sim_address = sim_address
        self.system_id = system_id
        self.handler = handler
        self.on_truth = on_truth
        self.on_origin = on_origin
        self.origin: GeodeticOrigin | None = None
        self._origin_fixes: list[tuple[float, float, float]] = []
        self.link: MavlinkUdp | None = None
        self.frames_run = 0
        self.frames_repeated = 0
        self._last_frame_us = -1
        self._last_answer: mavlink.MAVLink_message | None = None
        self._heartbeat_task: asyncio.Task[None] | None = None

    @property
    def time_us(self) -> int:
        """Simulated time of the newest frame (µs), -1 before the first."""
        return self._last_frame_us

    async def open(self) -> None:
        """Open the socket and start the 1 Hz heartbeat."""
        self.link = await MavlinkUdp.open(self.sim_address, self.system_id, 1, self._on_message)
        self._heartbeat_task = asyncio.create_task(self._heartbeat_loop())

    def close(self) -> None:
        """Stop the heartbeat and close the socket."""
        if self._heartbeat_task is not None:
            self._heartbeat_task.cancel()
        if self.link is not None:
            self.link.close()

    async def _heartbeat_loop(self) -> None:
        """HEARTBEAT every wall second; a warning when no frame came for PLANT_SILENT_S (none yet, or
        the plant stopped), and a line when frames come again."""
        assert self.link is not None
        silent_s, frames_seen = 0, 0
        while True:
            self.link.mav.heartbeat_send(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, mavlink.MAV_STATE_ACTIVE
            )
            await asyncio.sleep(1.0)
            frames = self.frames_run + self.frames_repeated
            if frames != frames_seen:
                if silent_s >= PLANT_SILENT_S:
                    log.info("plant frames arriving from %s", self.sim_address)
                silent_s, frames_seen = 0, frames
                continue
            silent_s += 1
            if silent_s == PLANT_SILENT_S:
                what = "no frame yet" if frames == 0 else f"no frame for {silent_s} s"
                log.warning("waiting for the plant at %s: %s (is sitl running?)", self.sim_address, what)

    def forward_motor_failure(self, failure_type: int, motor: int, thrust_frac: float) -> bool:
        """Send the plant a motor failure (COMMAND_LONG MAV_CMD_INJECT_FAILURE, unit motor; ``motor``
        1–4, 0 all; ``thrust_frac`` for type WRONG); False before the plant has sent a frame."""
        if self.link is None or self._last_frame_us < 0:
            return False
        self.link.mav.command_long_send(
            self.system_id, 1, mavlink.MAV_CMD_INJECT_FAILURE, 0,
            mavlink.FAILURE_UNIT_SYSTEM_MOTOR, failure_type, motor, thrust_frac, 0, 0, 0,
        )
        return True

    def _on_message(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        kind = msg.get_type()
        if kind == "HIL_SENSOR":
            self._on_sensor(msg, link)
        elif kind == "HIL_GPS":
            self._on_gps(msg)
        elif kind == "HIL_STATE_QUATERNION":
            self.on_truth(msg)
        elif kind == "BATTERY_STATUS":
            self.handler.on_battery(battery_sample(msg, max(self._last_frame_us, 0)))

    def _on_gps(self, msg: mavlink.MAVLink_hil_gps_message) -> None:
        lat_deg, lon_deg, alt_m = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        if self.origin is None:
            if msg.fix_type < 3:
                return
            self._origin_fixes.append((lat_deg, lon_deg, alt_m))
            if len(self._origin_fixes) < ORIGIN_FIXES:
                return
            self.origin = GeodeticOrigin(*np.mean(self._origin_fixes, axis=0).tolist())
            log.info("origin (home) set at %.7f, %.7f, %.2f m AMSL (mean of %d fixes)",
                     *dataclasses.astuple(self.origin), ORIGIN_FIXES)
            self.on_origin(self.origin)
        o = self.origin
        self.handler.on_gps(
            GpsSample(
                time_us=msg.time_usec,
                pos_ned_m=geodetic_to_ned(lat_deg, lon_deg, alt_m, o.lat_deg, o.lon_deg, o.alt_m),
                vel_ned_mps=np.array([msg.vn, msg.ve, msg.vd]) * 0.01,
                eph_m=msg.eph * 0.01,
                epv_m=msg.epv * 0.01,
                fix_type=msg.fix_type,
                satellites=msg.satellites_visible,
            )
        )

    def _on_sensor(self, msg: mavlink.MAVLink_hil_sensor_message, link: MavlinkUdp) -> None:
        t_us = msg.time_usec
        if t_us == self._last_frame_us and self._last_answer is not None:
            self.frames_repeated += 1
            link.send(self._last_answer)
            return
        if t_us < self._last_frame_us:
            log.warning("plant time went back from %d to %d us; following it", self._last_frame_us, t_us)
        self._last_frame_us = t_us
        updated = msg.fields_updated
        if updated & _ACCEL_GYRO_BITS != _ACCEL_GYRO_BITS:
            return
        imu = ImuSample(
            t_us, np.array([msg.xacc, msg.yacc, msg.zacc]), np.array([msg.xgyro, msg.ygyro, msg.zgyro])
        )
        baro = BaroSample(t_us, msg.pressure_alt) if updated & _PRESSURE_ALT_BIT else None
        mag = MagSample(t_us, np.array([msg.xmag, msg.ymag, msg.zmag])) if updated & _MAG_BITS else None
        motors, armed = self.handler.on_imu_frame(imu, baro, mag)
        self.frames_run += 1
        mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        self._last_answer = mavlink.MAVLink_hil_actuator_controls_message(
            t_us, [*motors, *_UNUSED_CONTROLS], mode, _LOCKSTEP_FLAG
        )
        link.send(self._last_answer)
        self.handler.on_frame_answered(t_us)


def battery_sample(msg: mavlink.MAVLink_battery_status_message, time_us: int) -> BatterySample:
    """A BATTERY_STATUS as a sample: the pack voltage is the sum of the cells reported (MAVLink puts a
    pack of unknown cells in ``voltages[0]``); -1 current or remaining means not reported."""
    cells = [v for v in msg.voltages if v != _CELL_UNUSED]
    return BatterySample(
        time_us=time_us,
        voltage_v=sum(cells) * 1e-3,
        current_a=msg.current_battery * 1e-2 if msg.current_battery != -1 else float("nan"),
        consumed_mah=float(msg.current_consumed) if msg.current_consumed != -1 else float("nan"),
        remaining_frac=msg.battery_remaining * 1e-2 if msg.battery_remaining != -1 else None,
        cells=len(cells),
    )
