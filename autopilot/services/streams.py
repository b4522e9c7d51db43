"""Telemetry streams on simulated time, and the commands that change them.

A :class:`StreamScheduler` holds, per MAVLink message id, a builder (returns the message, a list of
messages of that id, e.g. one NAMED_VALUE_INT per name, or None when there is nothing to say yet) and a
rate on simulated time. ``tick(now_us)`` sends every message that is due, together (one datagram per
link). Every link gets the default rate until it asks for another: rates are per link, as PX4 keeps
them per MAVLink instance, so one client cannot change what another receives. It answers, through a
:class:`CommandServer`:

- MAV_CMD_SET_MESSAGE_INTERVAL (511): param1 message id, param2 interval µs (-1 off, 0 default rate);
  a rate above ``max_rate_hz`` is capped. The rate applies to the link the command came on.
- MAV_CMD_GET_MESSAGE_INTERVAL (510): answered with MESSAGE_INTERVAL (-1 off) for the asking link.
- MAV_CMD_REQUEST_MESSAGE (512): param1 message id, sent once now (param7 = 2 broadcasts it, else it
  goes to the requester's link).
- MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (520): param1 = 1 sends AUTOPILOT_VERSION the same way.

A message id without a builder is DENIED; a builder with nothing to send yet is TEMPORARILY_REJECTED.
Requested messages follow their COMMAND_ACK.

A builder that raises (or builds a message that cannot be packed) costs that message only: the other
streams of the tick go out, the error is counted in :attr:`StreamScheduler.builder_errors` and logged
with its traceback at the 1st, 2nd, 4th, 8th … time. :meth:`StreamScheduler.restart` makes every
schedule due again when simulated time starts over (a restarted plant).
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot.services.commands import CommandRequest, CommandResult, CommandServer
from autopilot.services.links import LinkSet
from flightkit.simclock import USEC_PER_S, RateSchedule
from flightkit.transport import MavlinkUdp, mavlink

logger = logging.getLogger(__name__)

MessageBuilder = Callable[[], mavlink.MAVLink_message | list[mavlink.MAVLink_message] | None]


def _built(builder: MessageBuilder) -> list[mavlink.MAVLink_message]:
    """What ``builder`` has to send now, as a list (empty when it has nothing)."""
    built = builder()
    return built if isinstance(built, list) else [] if built is None else [built]


@dataclass
class _Stream:
    builder: MessageBuilder
    default_rate_hz: float
    schedule: RateSchedule  # the default rate, for every link without a rate of its own
    own: dict[MavlinkUdp, RateSchedule] = field(default_factory=dict)  # links that set their rate


class StreamScheduler:
    """Message id -> (builder, default rate Hz on simulated time); see the module docstring."""

    def __init__(self, links: LinkSet, max_rate_hz: float = 250.0) -> None:
        self.max_rate_hz = max_rate_hz
        self._links = links
        self._streams: dict[int, _Stream] = {}
        self._now_us = 0
        self._next_due_us = float("inf")  # the earliest next_us of all streams
        self.builder_errors = 0
        """Builders that raised, or built what could not be sent, since start."""

    def add(self, msg_id: int, builder: MessageBuilder, default_rate_hz: float = 0.0) -> None:
        """Stream ``msg_id`` at ``default_rate_hz`` (0: only on request) from ``builder``."""
        if msg_id in self._streams:
            raise ValueError(f"message {msg_id} already has a builder")
        if msg_id not in mavlink.mavlink_map:
            raise ValueError(f"unknown MAVLink message id {msg_id}")
        self._streams[msg_id] = _Stream(builder, default_rate_hz, RateSchedule(default_rate_hz, self._now_us))
        self._next_due_us = min(self._next_due_us, self._streams[msg_id].schedule.next_us)

    def rate_hz(self, msg_id: int, link: MavlinkUdp) -> float:
        """Current rate of ``msg_id`` on ``link`` (Hz, simulated time); 0 if off or unknown."""
        stream = self._streams.get(msg_id)
        if stream is None:
            return 0.0
        return stream.own.get(link, stream.schedule).rate_hz

    def tick(self, now_us: int) -> None:
        """Send every stream due at simulated time ``now_us``, in one datagram per link."""
        self._now_us = now_us
        if now_us < self._next_due_us:
            return
        with self._links.batch():
            for msg_id, stream in self._streams.items():
                try:
                    self._send_due(stream, now_us)
                except Exception:
                    self.builder_errors += 1
                    if self.builder_errors & (self.builder_errors - 1) == 0:  # 1, 2, 4, 8, ...: no log flood
                        name = mavlink.mavlink_map[msg_id].msgname
                        logger.exception("%s not sent (%d stream errors)", name, self.builder_errors)
        self._next_due_us = min(self._stream_next_us(stream) for stream in self._streams.values())

    def _send_due(self, stream: _Stream, now_us: int) -> None:
        """Send ``stream`` to the links it is due on at ``now_us``."""
        links = self._links
        if stream.schedule.due(now_us):
            if not stream.own:
                for msg in _built(stream.builder):
                    links.send(msg)
            elif followers := [link for link in links.links if link not in stream.own]:
                for msg in _built(stream.builder):
                    for link in followers:
                        links.reply(link, msg)
        for link, schedule in stream.own.items():
            if schedule.due(now_us):
                for msg in _built(stream.builder):
                    links.reply(link, msg)

    def restart(self) -> None:
        """Simulated time starts over (a restarted plant): every stream, on every link, is due at the next
        tick and keeps its rate."""
        self._now_us = 0
        for stream in self._streams.values():
            for schedule in (stream.schedule, *stream.own.values()):
                schedule.set_rate(schedule.rate_hz, 0)
        self._next_due_us = min((self._stream_next_us(s) for s in self._streams.values()), default=math.inf)

    @staticmethod
    def _stream_next_us(stream: _Stream) -> float:
        return min([stream.schedule.next_us, *(s.next_us for s in stream.own.values())])

    def set_interval(self, msg_id: int, interval_us: float, link: MavlinkUdp) -> bool:
        """Set the interval of ``msg_id`` on ``link`` (µs; -1 off, 0 default); False if unknown or invalid."""
        stream = self._streams.get(msg_id)
        if stream is None or math.isnan(interval_us) or interval_us < -1:
            return False
        if interval_us == 0:
            stream.own.pop(link, None)  # back to the default, in step with the other links
            return True
        rate_hz = 0.0 if interval_us == -1 else min(USEC_PER_S / interval_us, self.max_rate_hz)
        stream.own[link] = RateSchedule(rate_hz, self._now_us)
        self._next_due_us = min(self._next_due_us, stream.own[link].next_us)
        return True

    def send_now(self, msg_id: int, link: MavlinkUdp | None = None) -> CommandResult:
        """Build ``msg_id`` now and send it once, to ``link`` or (None) to every link.

        The message leaves on the next loop iteration, so the COMMAND_ACK of a request goes first.
        """
        stream = self._streams.get(msg_id)
        if stream is None:
            return CommandResult.denied()
        msgs = _built(stream.builder)
        if not msgs:
            return CommandResult.temporarily_rejected()
        loop = asyncio.get_running_loop()
        for each in msgs:
            if link is None:
                loop.call_soon(self._links.send, each)
            else:
                loop.call_soon(self._links.reply, link, each)
        return CommandResult.accepted()

    def register_commands(self, commands: CommandServer) -> None:
        """Handle SET/GET_MESSAGE_INTERVAL, REQUEST_MESSAGE and REQUEST_AUTOPILOT_CAPABILITIES."""
        commands.register(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, self._on_set_interval)
        commands.register(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, self._on_get_interval)
        commands.register(mavlink.MAV_CMD_REQUEST_MESSAGE, self._on_request_message)
        commands.register(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, self._on_request_capabilities)

    @staticmethod
    def _msg_id(value: float) -> int | None:
        return int(value) if math.isfinite(value) and value >= 0 and float(value).is_integer() else None

    def _on_set_interval(self, request: CommandRequest) -> CommandResult:
        msg_id = self._msg_id(request.params[0])
        if msg_id is None or not self.set_interval(msg_id, request.params[1], request.link):
            return CommandResult.denied()
        return CommandResult.accepted()

    def _on_get_interval(self, request: CommandRequest) -> CommandResult:
        msg_id = self._msg_id(request.params[0])
        if msg_id is None or msg_id not in self._streams:
            return CommandResult.denied()
        rate_hz = self.rate_hz(msg_id, request.link)
        interval_us = round(USEC_PER_S / rate_hz) if rate_hz > 0 else -1
        self._links.reply(request.link, mavlink.MAVLink_message_interval_message(msg_id, interval_us))
        return CommandResult.accepted()

    def _on_request_message(self, request: CommandRequest) -> CommandResult:
        msg_id = self._msg_id(request.params[0])
        if msg_id is None:
            return CommandResult.denied()
        return self.send_now(msg_id, None if request.params[6] == 2 else request.link)

    def _on_request_capabilities(self, request: CommandRequest) -> CommandResult:
        if request.params[0] != 1:
            return CommandResult.accepted()  # "1: request autopilot version"; 0 asks for nothing
        return self.send_now(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, request.link)
