"""What the commander tells the outside: command outcomes and events the wiring turns into MAVLink.

Events map to STATUSTEXT (:class:`StatusText`, and :class:`FrameFailed` held back when repeated),
MISSION_ITEM_REACHED (:class:`ItemReached`), MISSION_CURRENT (:class:`MissionCurrentChanged`), an
immediate HEARTBEAT (:class:`ModeChanged`, :class:`ArmedChanged`) and an immediate HOME_POSITION
(:class:`HomeSet`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Literal

from pymavlink.dialects.v20 import common as mavlink

from flightkit.home import Home

Result = Literal["ACCEPTED", "DENIED", "TEMPORARILY_REJECTED", "FAILED"]


class Severity(IntEnum):
    """MAV_SEVERITY."""

    EMERGENCY = mavlink.MAV_SEVERITY_EMERGENCY
    ALERT = mavlink.MAV_SEVERITY_ALERT
    CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
    ERROR = mavlink.MAV_SEVERITY_ERROR
    WARNING = mavlink.MAV_SEVERITY_WARNING
    NOTICE = mavlink.MAV_SEVERITY_NOTICE
    INFO = mavlink.MAV_SEVERITY_INFO
    DEBUG = mavlink.MAV_SEVERITY_DEBUG


@dataclass(frozen=True)
class CommandOutcome:
    """The answer to a command: ``result`` names the MAV_RESULT; ``reason`` says why when refused.

    DENIED: invalid whatever the state (bad value, unsupported mode, pre-arm failure).
    TEMPORARILY_REJECTED: valid, but not in the current state. The commander emits no event for a
    refusal: the command server announces ``reason`` (STATUSTEXT) with the COMMAND_ACK.
    """

    accepted: bool
    result: Result
    reason: str = ""


ACCEPTED = CommandOutcome(True, "ACCEPTED")


@dataclass(frozen=True)
class StatusText:
    """A message for the operator (STATUSTEXT)."""

    severity: Severity
    text: str


@dataclass(frozen=True)
class FrameFailed:
    """A frame (or a sample) of the flight core raised and was answered safe: a STATUSTEXT (critical)
    that the wiring holds back when the same text repeats (``StatusText.refused``)."""

    text: str


@dataclass(frozen=True)
class ItemReached:
    """Mission item ``seq`` was reached (MISSION_ITEM_REACHED)."""

    seq: int


@dataclass(frozen=True)
class MissionCurrentChanged:
    """The current mission item or the mission state changed (MISSION_CURRENT)."""

    seq: int
    mission_state: int


@dataclass(frozen=True)
class ModeChanged:
    """The flight mode changed."""

    main: int
    sub: int
    custom_mode: int


@dataclass(frozen=True)
class ArmedChanged:
    """The vehicle armed or disarmed."""

    armed: bool


@dataclass(frozen=True)
class HomeSet:
    """Home was set (from the origin's first fix, at arming, at a launch, or by DO_SET_HOME)."""

    home: Home


Event = StatusText | ItemReached | MissionCurrentChanged | ModeChanged | ArmedChanged | HomeSet
