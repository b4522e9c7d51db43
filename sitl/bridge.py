"""The HIL bridge: the plant's only contact with the outside (shared/CONTRACT.md "Plant ⇄ autopilot").

Lockstep over one ``udpin`` :class:`~flightkit.transport.MavlinkUdp`. Nothing happens before the
autopilot's first HEARTBEAT; from then on, for each frame at simulated time t the bridge sends the
frame's datagrams, waits for the HIL_ACTUATOR_CONTROLS with ``time_usec == t`` (stale ones are
ignored), re-sends the same bytes after a short wall-clock timeout, and only then advances the plant.
A HEARTBEAT from a new address (a restarted autopilot) makes that address the peer and gets it the
pending frame at once. ``speed`` > 0 throttles simulated time to ``speed`` × wall time.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass

from flightkit.addresses import LinkAddress
from flightkit.transport import MavlinkUdp, mavlink
from sitl.dynamics import MotorCommands
from sitl.plant import Plant

log = logging.getLogger("sitl.bridge")

RESEND_TIMEOUT_S = 0.05
"""Wall-clock wait for an answer before the pending frame is sent again."""

MAX_THROTTLE_LAG_S = 0.25
"""When the plant falls further than this behind ``speed`` × wall time it stops trying to catch up."""


@dataclass
class BridgeStats:
    """Counters since the bridge opened."""

    frames_answered: int = 0
    resends: int = 0
    ignored_answers: int = 0  # stale or duplicate: not for the pending frame
    nan_controls: int = 0
    peer_changes: int = 0


class HilBridge:
    """Runs a :class:`Plant` in lockstep with one autopilot over UDP."""

    def __init__(self, plant: Plant, speed: float, resend_timeout_s: float = RESEND_TIMEOUT_S) -> None:
        self.plant = plant
        self.speed = speed
        self.resend_timeout_s = resend_timeout_s
        self.stats = BridgeStats()
        self.link: MavlinkUdp | None = None
        self._peer: tuple[str, int] | None = None
        self._started: asyncio.Future[None] | None = None
        self._answer: asyncio.Future[MotorCommands | None] | None = None
        self._pending_us = -1
        self._pending: list[bytes] = []
        self._resend_handle: asyncio.TimerHandle | None = None
        self._stopping = False

    async def open(self, host: str, port: int) -> None:
        """Bind ``host:port``; raises :class:`~flightkit.addresses.AddressError` when it cannot."""
        self.link = await MavlinkUdp.open(LinkAddress("udpin", host, port), 1, 1, self._on_message)
        self._started = asyncio.get_running_loop().create_future()

    def close(self) -> None:
        """Close the socket."""
        if self.link is not None:
            self.link.close()

    def stop(self) -> None:
        """Make :meth:`run` return after the current step (safe from a signal handler)."""
        self._stopping = True
        for future in (self._started, self._answer):
            if future is not None and not future.done():
                future.set_result(None)

    async def run(self) -> None:
        """Wait for the autopilot, then run the lockstep loop until :meth:`stop`."""
        assert self._started is not None, "open() first"
        await self._started
        loop = asyncio.get_running_loop()
        plant = self.plant
        wall_anchor_s, sim_anchor_s = loop.time(), plant.time_s
        while not self._stopping:
            self._pending_us = plant.time_us
            self._pending = plant.frame()
            self._answer = loop.create_future()
            self._send_pending()
            self._resend_handle = loop.call_later(self.resend_timeout_s, self._resend)
            try:
                commands = await self._answer
            finally:
                self._resend_handle.cancel()
            if commands is None:
                break
            plant.advance(commands)
            self.stats.frames_answered += 1
            if self.speed > 0.0:
                delay_s = wall_anchor_s + (plant.time_s - sim_anchor_s) / self.speed - loop.time()
                if delay_s > 0.0:
                    await asyncio.sleep(delay_s)
                elif delay_s < -MAX_THROTTLE_LAG_S:
                    wall_anchor_s, sim_anchor_s = loop.time(), plant.time_s

    def summary(self) -> str:
        """One line of counters for the exit log."""
        s, p = self.stats, self.plant
        malformed = self.link.stats.malformed_dropped if self.link is not None else 0
        return (
            f"sim time {p.time_s:.3f} s, frames {s.frames_answered}, resends {s.resends}, "
            f"ignored answers {s.ignored_answers}, NaN controls {s.nan_controls}, "
            f"peer changes {s.peer_changes}, malformed datagrams dropped {malformed}, "
            f"touchdowns {p.touchdowns}, hard landings {p.hard_landings}"
        )

    def _send_pending(self) -> None:
        assert self.link is not None
        for datagram in self._pending:
            self.link.write(datagram)

    def _resend(self) -> None:
        if self._answer is None or self._answer.done():
            return
        self.stats.resends += 1
        log.debug("no answer for t=%d us: re-sending", self._pending_us)
        self._send_pending()
        self._resend_handle = asyncio.get_running_loop().call_later(self.resend_timeout_s, self._resend)

    def _on_message(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        kind = msg.get_type()
        if kind == "HIL_ACTUATOR_CONTROLS":
            self._on_actuators(msg)
        elif kind == "HEARTBEAT":
            self._on_heartbeat(msg, link.last_sender)

    def _on_heartbeat(self, msg: mavlink.MAVLink_heartbeat_message, sender: tuple[str, int] | None) -> None:
        self.plant.encoder.system_id = msg.get_srcSystem()
        if self._peer is None:
            self._peer = sender
            log.info("autopilot sysid %d at %s: starting lockstep", msg.get_srcSystem(), sender)
            if self._started is not None and not self._started.done():
                self._started.set_result(None)
        elif sender != self._peer:
            self.stats.peer_changes += 1
            log.info("new autopilot at %s (was %s): re-sending the pending frame", sender, self._peer)
            self._peer = sender
            if self._answer is not None and not self._answer.done():
                self._send_pending()

    def _on_actuators(self, msg: mavlink.MAVLink_hil_actuator_controls_message) -> None:
        if self._answer is None or self._answer.done() or msg.time_usec != self._pending_us:
            self.stats.ignored_answers += 1
            return
        commands = []
        for value in msg.controls[:4]:
            if math.isnan(value):
                self.stats.nan_controls += 1
                value = 0.0
            commands.append(min(1.0, max(0.0, value)))
        if not msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            commands = [0.0, 0.0, 0.0, 0.0]
        self._answer.set_result((commands[0], commands[1], commands[2], commands[3]))
