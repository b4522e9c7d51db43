"""The HIL bridge: the plant's only contact with the outside (shared/CONTRACT.md "Plant ⇄ autopilot").

Lockstep over one ``udpin`` :class:`~flightkit.transport.MavlinkUdp`. Nothing happens before the
autopilot's first HEARTBEAT; from then on, for each frame at simulated time t the bridge sends the
frame's packets in one datagram, waits for the HIL_ACTUATOR_CONTROLS with ``time_usec == t`` (stale
ones are ignored), re-sends the same bytes after a short wall-clock timeout, and only then advances
the plant. The loop runs in the receive callback: an answer advances the plant and sends the next
frame at once, with no task switch in between. ``speed`` > 0 throttles simulated time to ``speed`` ×
wall time. A COMMAND_LONG MAV_CMD_INJECT_FAILURE for unit motor from the peer (the autopilot
forwarding a ground station's) fails a motor from the pending frame on
(:func:`sitl.motor_failures.failures_of_command`).

The plant answers its current peer only, the address whose HEARTBEAT started the loop. Datagrams from
any other address are dropped before they are decoded (counted, logged at most every 10 s) while the
peer is live; once the peer has been silent for :data:`PEER_TAKEOVER_SILENCE_S` wall seconds, a
HEARTBEAT from a new address (an autopilot restarted on another port) makes that address the peer and
gets it the pending frame at once. So a live autopilot cannot be taken over, and only the peer's
HIL_ACTUATOR_CONTROLS, HEARTBEAT and INJECT_FAILURE are acted on.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass

from flightkit.addresses import LinkAddress
from flightkit.ratelimit import RepeatLimiter, with_held_count
from flightkit.transport import Address, MavlinkUdp, mavlink
from sitl.dynamics import MotorCommands
from sitl.motor_failures import failures_of_command
from sitl.plant import Plant

log = logging.getLogger("sitl.bridge")

RESEND_TIMEOUT_S = 0.05
"""Wall-clock wait for an answer before the pending frame is sent again."""

MAX_THROTTLE_LAG_S = 0.25
"""When the plant falls further than this behind ``speed`` × wall time it stops trying to catch up."""

PEER_TAKEOVER_SILENCE_S = 1.0
"""Wall time the peer must have been silent before another address can become the peer."""

_TIMER_SLACK_S = 1e-3
"""A timer may run a hair before its time; a re-send that is due this soon counts as due."""


@dataclass
class BridgeStats:
    """Counters since the bridge opened."""

    frames_answered: int = 0
    resends: int = 0
    ignored_answers: int = 0  # stale or duplicate: not for the pending frame
    nan_controls: int = 0
    peer_changes: int = 0
    failures_injected: int = 0
    foreign_datagrams: int = 0  # from an address other than the live peer: dropped


class HilBridge:
    """Runs a :class:`Plant` in lockstep with one autopilot over UDP."""

    def __init__(self, plant: Plant, speed: float, resend_timeout_s: float = RESEND_TIMEOUT_S) -> None:
        self.plant = plant
        self.speed = speed
        self.resend_timeout_s = resend_timeout_s
        self.stats = BridgeStats()
        self.link: MavlinkUdp | None = None
        self._peer: Address | None = None
        self._peer_heard_s = 0.0  # loop time of the peer's latest datagram
        self._foreign_log = RepeatLimiter(per_window=1, window_s=10.0, max_keys=1)
        self._done: asyncio.Future[None] | None = None  # stop() or a failure of the plant
        self._waiting = False  # the pending frame is sent and not answered yet
        self._pending_us = -1
        self._pending = b""
        self._sent_s = 0.0  # loop time of the pending frame's latest send
        self._watchdog: asyncio.TimerHandle | None = None
        self._next_frame: asyncio.TimerHandle | None = None  # a throttled frame waiting for its time
        self._wall_anchor_s = self._sim_anchor_s = 0.0
        self._stopping = False
        self._loop: asyncio.AbstractEventLoop | None = None

    async def open(self, host: str, port: int) -> None:
        """Bind ``host:port``; raises :class:`~flightkit.addresses.AddressError` when it cannot."""
        self._loop = asyncio.get_running_loop()
        self.link = await MavlinkUdp.open(
            LinkAddress("udpin", host, port), 1, 1, self._on_message, accept_sender=self._accepts
        )
        self._done = self._loop.create_future()

    def close(self) -> None:
        """Close the socket."""
        if self.link is not None:
            self.link.close()

    def stop(self) -> None:
        """Make :meth:`run` return; no frame is sent after this (safe from a signal handler)."""
        self._stopping = True
        if self._done is not None and not self._done.done():
            self._done.set_result(None)

    async def run(self) -> None:
        """Wait for the autopilot, then run the lockstep loop until :meth:`stop`.

        An error of the plant (raised in the receive callback) is raised here.
        """
        assert self._done is not None, "open() first"
        try:
            await self._done
        finally:
            for handle in (self._watchdog, self._next_frame):
                if handle is not None:
                    handle.cancel()

    def summary(self) -> str:
        """One line of counters for the exit log."""
        s, p = self.stats, self.plant
        malformed = self.link.stats.malformed_dropped if self.link is not None else 0
        return (
            f"sim time {p.time_s:.3f} s, frames {s.frames_answered}, resends {s.resends}, "
            f"ignored answers {s.ignored_answers}, NaN controls {s.nan_controls}, "
            f"peer changes {s.peer_changes}, foreign datagrams dropped {s.foreign_datagrams}, "
            f"failures injected {s.failures_injected}, "
            f"malformed datagrams dropped {malformed}, "
            f"touchdowns {p.touchdowns}, hard landings {p.hard_landings}"
        )

    # -- the lockstep loop --------------------------------------------------------------------------

    def _start(self) -> None:
        loop = self._loop
        assert loop is not None
        self._wall_anchor_s, self._sim_anchor_s = loop.time(), self.plant.time_s
        self._send_frame()
        self._watchdog = loop.call_at(self._sent_s + self.resend_timeout_s, self._watch)

    def _send_frame(self) -> None:
        """Make the frame at the plant's time the pending one and send it."""
        self._next_frame = None
        if self._stopping:
            return
        plant = self.plant
        self._pending_us = plant.time_us
        self._pending = b"".join(plant.frame())
        self._waiting = True
        self._send_pending()

    def _send_pending(self) -> None:
        assert self.link is not None and self._loop is not None
        self.link.peer = self._peer  # the peer only: not whoever (after a silence) spoke last
        self.link.write(self._pending)
        self._sent_s = self._loop.time()

    def _advance(self, commands: MotorCommands) -> None:
        """Apply the answer, then send the next frame now or, throttled, when its wall time comes."""
        plant = self.plant
        plant.advance(commands)
        self.stats.frames_answered += 1
        if self.speed > 0.0:
            loop = self._loop
            assert loop is not None
            delay_s = self._wall_anchor_s + (plant.time_s - self._sim_anchor_s) / self.speed - loop.time()
            if delay_s > 0.0:
                self._next_frame = loop.call_later(delay_s, self._send_frame)
                return
            if delay_s < -MAX_THROTTLE_LAG_S:
                self._wall_anchor_s, self._sim_anchor_s = loop.time(), plant.time_s
        self._send_frame()

    def _watch(self) -> None:
        """Re-send the pending frame once it has waited ``resend_timeout_s``; then look again when due."""
        loop = self._loop
        assert loop is not None
        now_s = loop.time()
        if self._waiting and now_s >= self._sent_s + self.resend_timeout_s - _TIMER_SLACK_S:
            self.stats.resends += 1
            log.debug("no answer for t=%d us: re-sending", self._pending_us)
            self._send_pending()
        next_s = self._sent_s + self.resend_timeout_s if self._waiting else now_s + self.resend_timeout_s
        self._watchdog = loop.call_at(next_s, self._watch)

    # -- receiving ----------------------------------------------------------------------------------

    def _accepts(self, sender: Address) -> bool:
        """The transport's gate: the peer, or anyone while there is no live peer (checked before decoding)."""
        assert self._loop is not None
        now_s = self._loop.time()
        if sender == self._peer:
            self._peer_heard_s = now_s
            return True
        if self._peer is None or now_s - self._peer_heard_s >= PEER_TAKEOVER_SILENCE_S:
            return True
        self.stats.foreign_datagrams += 1
        held = self._foreign_log.admit("foreign")
        if held is not None:
            log.warning("%s", with_held_count(
                f"ignoring {sender[0]}:{sender[1]}: this plant serves the autopilot at {self._peer[0]}:"
                f"{self._peer[1]} (one plant serves one autopilot)", held))
        return False

    def _on_message(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        kind = msg.get_type()
        sender = link.last_sender
        if sender != self._peer:  # no peer yet, or the peer fell silent: only a HEARTBEAT takes over
            if kind == "HEARTBEAT":
                self._on_new_peer(msg, sender)
            return
        if kind == "HIL_ACTUATOR_CONTROLS":
            self._on_actuators(msg)
        elif kind == "HEARTBEAT":
            self.plant.encoder.system_id = msg.get_srcSystem()
        elif kind == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_INJECT_FAILURE:
            self._on_inject_failure(msg)

    def _on_inject_failure(self, msg: mavlink.MAVLink_command_long_message) -> None:
        """A motor failure forwarded by the peer (param1 unit, param2 type, param3 instance, param4
        thrust fraction of a degraded motor); anything else is logged and ignored."""
        if msg.param1 != mavlink.FAILURE_UNIT_SYSTEM_MOTOR:
            log.warning("INJECT_FAILURE of unit %g: the plant fails motors only; ignored", msg.param1)
            return
        try:
            failures = failures_of_command(int(msg.param2), int(msg.param3), msg.param4, self.plant.time_s)
        except ValueError as exc:
            log.warning("INJECT_FAILURE ignored: %s", exc)
            return
        for failure in failures:
            self.plant.fail_motor(failure)
        self.stats.failures_injected += 1

    def _on_new_peer(self, msg: mavlink.MAVLink_heartbeat_message, sender: Address | None) -> None:
        assert self._loop is not None and sender is not None
        self.plant.encoder.system_id = msg.get_srcSystem()
        previous, self._peer, self._peer_heard_s = self._peer, sender, self._loop.time()
        if previous is None:
            log.info("autopilot sysid %d at %s: starting lockstep", msg.get_srcSystem(), sender)
            if not self._stopping:
                self._start()
            return
        self.stats.peer_changes += 1
        log.info("new autopilot at %s (%s silent): re-sending the pending frame", sender, previous)
        if self._waiting:
            self._send_pending()

    def _on_actuators(self, msg: mavlink.MAVLink_hil_actuator_controls_message) -> None:
        if not self._waiting or msg.time_usec != self._pending_us:
            self.stats.ignored_answers += 1
            return
        self._waiting = False
        commands = []
        for value in msg.controls[:4]:
            if math.isnan(value):
                self.stats.nan_controls += 1
                value = 0.0
            commands.append(min(1.0, max(0.0, value)))
        if not msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            commands = [0.0, 0.0, 0.0, 0.0]
        try:
            self._advance((commands[0], commands[1], commands[2], commands[3]))
        except Exception as exc:  # in a receive callback: hand it to run() rather than to asyncio's log
            assert self._done is not None
            if not self._done.done():
                self._done.set_exception(exc)
