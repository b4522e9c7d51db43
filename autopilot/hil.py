"""The HIL link to the plant (shared/CONTRACT.md "Plant ⇄ autopilot"): the autopilot's only contact
with the simulator.

It sends HEARTBEAT at 1 Hz (wall clock: the plant starts on the first one), decodes HIL_SENSOR /
HIL_GPS into :mod:`autopilot.topics` samples (GPS fixes geodetic, as the receiver gives them: the
estimator places them in its frame), hands each IMU frame to the flight core and answers it
with exactly one HIL_ACTUATOR_CONTROLS stamped with the frame's ``time_usec``; only then does the
handler do the frame's remaining work (telemetry), while the plant already computes the next frame.
A re-sent frame (same ``time_usec``) is answered with the same controls and not run again, and the
HIL_GPS re-sent with it (a fix with the ``time_usec`` of the last one) is not taken twice: what the
estimator sees does not depend on the plant's wall-clock resends. A frame
whose ``time_usec`` is earlier than the last one means the plant restarted (shared/CONTRACT.md; on
loopback, datagrams are not reordered): the handler is told (:meth:`FrameHandler.on_plant_restart`:
disarm, estimator, schedules and commander start over) and the frame runs as the new plant's first.
HIL_STATE_QUATERNION (truth) is passed on for relaying only; it never reaches the estimator.
BATTERY_STATUS (the plant's pack monitor) becomes a :class:`~autopilot.topics.BatterySample`.
Datagrams from any address other than ``--sim`` are dropped before they are decoded (counted in
``link.stats.foreign_dropped``, logged at most every 10 s): only the plant speaks on this link.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Protocol

from autopilot.hil_samples import battery_sample, gnss_fix, sensor_frame
from autopilot.topics import BaroSample, BatterySample, GnssFix, ImuSample, MagSample
from flightkit.addresses import LinkAddress
from flightkit.ratelimit import RepeatLimiter, with_held_count
from flightkit.transport import Address, MavlinkUdp, mavlink

log = logging.getLogger("autopilot.hil")

_LOCKSTEP_FLAG = 1
_UNUSED_CONTROLS = (0.0,) * 12  # HIL_ACTUATOR_CONTROLS channels 5-16
PLANT_SILENT_S = 5  # wall seconds without a frame before the autopilot says it is waiting for the plant


class FrameHandler(Protocol):
    """What the flight core offers the HIL link."""

    def on_gps(self, fix: GnssFix) -> None:
        """A GPS fix arrived; fuse it with the next IMU frame."""

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[tuple[float, float, float, float], bool]:
        """Run one 250 Hz frame; the four normalised motor commands and whether armed."""

    def on_frame_answered(self, time_us: int) -> None:
        """The frame at ``time_us`` is answered: do what the plant need not wait for."""

    def on_battery(self, battery: BatterySample) -> None:
        """The plant's pack reported its numbers."""

    def on_plant_restart(self) -> None:
        """The plant started over (its time went back); the next frame is its first."""


class HilLink:
    """Bridge between the plant's UDP socket and a :class:`FrameHandler`."""

    def __init__(
        self,
        sim_address: LinkAddress,
        system_id: int,
        handler: FrameHandler,
        on_truth: Callable[[mavlink.MAVLink_hil_state_quaternion_message], None],
    ) -> None:
        self.sim_address = sim_address
        self.system_id = system_id
        self.handler = handler
        self.on_truth = on_truth
        self.link: MavlinkUdp | None = None
        self.frames_run = 0
        self.frames_repeated = 0
        self.plant_restarts = 0
        self._last_frame_us = -1
        self._last_fix_us = -1
        self._last_answer: mavlink.MAVLink_message | None = None
        self._heartbeat_task: asyncio.Task[None] | None = None
        self._foreign_log = RepeatLimiter(per_window=1, window_s=10.0, max_keys=1)

    @property
    def time_us(self) -> int:
        """Simulated time of the newest frame (µs), -1 before the first."""
        return self._last_frame_us

    async def open(self) -> None:
        """Open the socket and start the 1 Hz heartbeat."""
        self.link = await MavlinkUdp.open(
            self.sim_address, self.system_id, 1, self._on_message, accept_sender=self._from_plant
        )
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

    def _from_plant(self, sender: Address) -> bool:
        """True for the ``--sim`` address; anything else is logged (at most every 10 s) and dropped."""
        if sender == (self.sim_address.host, self.sim_address.port):
            return True
        held = self._foreign_log.admit("foreign")
        if held is not None:
            plant = f"{self.sim_address.host}:{self.sim_address.port}"
            text = f"HIL datagram from {sender[0]}:{sender[1]} ignored: the plant is {plant}"
            log.warning("%s", with_held_count(text, held))
        return False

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
        if msg.time_usec == self._last_fix_us:  # the fix again, in the datagram of a re-sent frame
            return
        self._last_fix_us = msg.time_usec
        self.handler.on_gps(gnss_fix(msg))

    def _on_sensor(self, msg: mavlink.MAVLink_hil_sensor_message, link: MavlinkUdp) -> None:
        t_us = msg.time_usec
        if t_us == self._last_frame_us and self._last_answer is not None:
            self.frames_repeated += 1
            link.send(self._last_answer)
            return
        if t_us < self._last_frame_us:
            self.plant_restarts += 1
            log.warning("plant time went back from %d to %d us: the plant restarted; starting over",
                        self._last_frame_us, t_us)
            self._last_answer = None
            self.handler.on_plant_restart()
        self._last_frame_us = t_us
        frame = sensor_frame(msg)
        if frame is None:
            return
        motors, armed = self.handler.on_imu_frame(frame.imu, frame.baro, frame.mag)
        self.frames_run += 1
        mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        self._last_answer = mavlink.MAVLink_hil_actuator_controls_message(
            t_us, [*motors, *_UNUSED_CONTROLS], mode, _LOCKSTEP_FLAG
        )
        link.send(self._last_answer)
        self.handler.on_frame_answered(t_us)
