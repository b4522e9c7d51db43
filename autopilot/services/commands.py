"""The MAVLink command protocol: COMMAND_LONG / COMMAND_INT -> a registered handler -> one COMMAND_ACK.

Handlers are registered by MAV_CMD id and return a :class:`CommandResult`. Every command gets exactly
one COMMAND_ACK on the link it came from, addressed to its sender. A COMMAND_LONG repeated by the same
sender with a higher ``confirmation`` (a retransmission: the first ACK was lost) within
``duplicate_window_s`` wall seconds gets the first result again and is not executed twice; COMMAND_INT
has no ``confirmation`` field, so each one is executed. Unregistered commands are answered
MAV_RESULT_UNSUPPORTED. A refusal with a reason (DENIED, TEMPORARILY_REJECTED, FAILED) also goes out as
a STATUSTEXT; a handler that raises is logged and answered MAV_RESULT_FAILED.
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.services.links import LinkSet
from autopilot.services.statustext import StatusText
from flightkit.mavfields import INT32_MAX  # COMMAND_INT x/y "not set"
from flightkit.transport import MavlinkUdp, mavlink

logger = logging.getLogger(__name__)



@dataclass(frozen=True)
class CommandResult:
    """What a handler answers: a MAV_RESULT, an optional reason (sent as STATUSTEXT) and result_param2."""

    result: int
    reason: str = ""
    result_param2: int = 0

    @classmethod
    def accepted(cls) -> CommandResult:
        """MAV_RESULT_ACCEPTED."""
        return cls(mavlink.MAV_RESULT_ACCEPTED)

    @classmethod
    def denied(cls, reason: str = "") -> CommandResult:
        """MAV_RESULT_DENIED: invalid in any state (bad parameters)."""
        return cls(mavlink.MAV_RESULT_DENIED, reason)

    @classmethod
    def temporarily_rejected(cls, reason: str = "") -> CommandResult:
        """MAV_RESULT_TEMPORARILY_REJECTED: valid, but not now."""
        return cls(mavlink.MAV_RESULT_TEMPORARILY_REJECTED, reason)

    @classmethod
    def failed(cls, reason: str = "") -> CommandResult:
        """MAV_RESULT_FAILED: valid, tried, did not work."""
        return cls(mavlink.MAV_RESULT_FAILED, reason)

    @classmethod
    def unsupported(cls) -> CommandResult:
        """MAV_RESULT_UNSUPPORTED: unknown command."""
        return cls(mavlink.MAV_RESULT_UNSUPPORTED)


@dataclass(frozen=True)
class CommandRequest:
    """One received command, from COMMAND_LONG or COMMAND_INT.

    ``params`` are param1…param7; from COMMAND_INT, param5/param6 are the integer ``x``/``y`` as sent
    (degE7 in global frames) and ``frame`` is its MAV_FRAME (None for COMMAND_LONG).
    """

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    source_system: int
    source_component: int
    link: MavlinkUdp

    @property
    def lat_deg(self) -> float:
        """Latitude (deg) of a global-frame command; NaN if not given."""
        return self._degrees(self.params[4])

    @property
    def lon_deg(self) -> float:
        """Longitude (deg) of a global-frame command; NaN if not given."""
        return self._degrees(self.params[5])

    def _degrees(self, value: float) -> float:
        if self.frame is None:
            return value
        return math.nan if value == INT32_MAX else value * 1e-7


CommandHandler = Callable[[CommandRequest], CommandResult]


@dataclass
class _Answered:
    confirmation: int
    result: CommandResult
    wall_s: float


class CommandServer:
    """Dispatches commands received on a :class:`LinkSet` to handlers registered by MAV_CMD id."""

    def __init__(
        self,
        links: LinkSet,
        statustext: StatusText,
        duplicate_window_s: float = 5.0,
        wall_clock: Callable[[], float] = time.monotonic,
        max_answered: int = 256,
    ) -> None:
        self.handler_errors = 0
        self._links = links
        self._statustext = statustext
        self._duplicate_window_s = duplicate_window_s
        self._wall_clock = wall_clock
        self._max_answered = max_answered
        self._handlers: dict[int, CommandHandler] = {}
        # (link, sysid, compid, command) -> the first answer, oldest first
        self._answered: OrderedDict[tuple[MavlinkUdp, int, int, int], _Answered] = OrderedDict()
        links.subscribe("COMMAND_LONG", self._on_command_long)
        links.subscribe("COMMAND_INT", self._on_command_int)

    def register(self, command: int, handler: CommandHandler) -> None:
        """Handle MAV_CMD ``command`` with ``handler``; each command has one handler."""
        if command in self._handlers:
            raise ValueError(f"{command_name(command)} already has a handler")
        self._handlers[command] = handler

    def _on_command_long(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        request = CommandRequest(
            msg.command,
            (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7),
            None, msg.get_srcSystem(), msg.get_srcComponent(), link,
        )
        key = (link, request.source_system, request.source_component, request.command)
        now_s = self._wall_clock()
        self._forget_older_than(now_s - self._duplicate_window_s)
        previous = self._answered.get(key)
        if previous is not None and msg.confirmation > previous.confirmation:
            previous.confirmation = msg.confirmation
            logger.debug("%s repeated: answered again", command_name(msg.command))
            self._ack(request, previous.result)
            return
        result = self._execute(request)
        self._answered[key] = _Answered(msg.confirmation, result, now_s)
        self._answered.move_to_end(key)
        if len(self._answered) > self._max_answered:
            self._answered.popitem(last=False)

    @property
    def answers_kept(self) -> int:
        """COMMAND_LONG answers kept to recognise retransmissions."""
        return len(self._answered)

    def _forget_older_than(self, wall_s: float) -> None:
        """Drop the answers given before ``wall_s`` (the table is in the order they were given)."""
        answered = self._answered
        while answered and next(iter(answered.values())).wall_s < wall_s:
            answered.popitem(last=False)

    def _on_command_int(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        request = CommandRequest(
            msg.command,
            (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z),
            msg.frame, msg.get_srcSystem(), msg.get_srcComponent(), link,
        )
        self._execute(request)

    def _execute(self, request: CommandRequest) -> CommandResult:
        handler = self._handlers.get(request.command)
        if handler is None:
            result = CommandResult.unsupported()
        else:
            try:
                result = handler(request)
            except Exception:
                self.handler_errors += 1
                if self.handler_errors & (self.handler_errors - 1) == 0:  # 1, 2, 4, 8, ...: no log flood
                    name = command_name(request.command)
                    logger.exception("handler of %s failed (%d failures)", name, self.handler_errors)
                result = CommandResult.failed("internal error")
        if result.reason and result.result != mavlink.MAV_RESULT_ACCEPTED:
            self._statustext.refused(f"{command_name(request.command)}: {result.reason}")
        self._ack(request, result)
        return result

    def _ack(self, request: CommandRequest, result: CommandResult) -> None:
        ack = mavlink.MAVLink_command_ack_message(
            request.command, result.result, 0, result.result_param2,
            request.source_system, request.source_component,
        )
        self._links.reply(request.link, ack)


def command_name(command: int) -> str:
    """``MAV_CMD_NAV_TAKEOFF`` -> ``NAV_TAKEOFF``; the number if unknown."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"command {command}"
