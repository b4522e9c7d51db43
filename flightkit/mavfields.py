"""MAVLink fields from Python numbers.

Integer fields (:func:`int16`, :func:`int32`, :func:`uint16`): a finite value is rounded and clamped to
the field's range; a NaN or an infinity becomes the type's maximum, MAVLink's usual "unknown"
(GLOBAL_POSITION_INT ``hdg``, GPS_RAW_INT ``eph``, COMMAND_INT ``x``/``y``). So a message built from a
broken estimate is still sent, with values a ground station reads as unknown, instead of raising
(``round(nan)``) or failing to pack (a value beyond the field).

Float fields are float32 on the wire: NaN and ±inf travel as they are ("unknown" for NaN), and
:func:`fit_float32` turns a finite value beyond float32's range into ±inf, which a message cannot
otherwise be packed with (``MavlinkUdp.send`` does it when packing fails).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pymavlink is imported by flightkit.transport, after it has chosen MAVLink 2
    from pymavlink.dialects.v20.common import MAVLink_message

INT16_MAX = 2**15 - 1
INT32_MAX = 2**31 - 1
UINT16_MAX = 2**16 - 1
FLOAT32_MAX = 3.4028234663852886e38


def clamped_int(value: float, low: int, high: int, unknown: int) -> int:
    """``value`` rounded and clamped to ``low``…``high``; ``unknown`` for NaN or ±inf."""
    if not math.isfinite(value):
        return unknown
    return max(low, min(high, round(value)))


def int16(value: float) -> int:
    """An int16_t field (INT16_MAX when not finite)."""
    return clamped_int(value, -INT16_MAX - 1, INT16_MAX, INT16_MAX)


def int32(value: float) -> int:
    """An int32_t field (INT32_MAX when not finite)."""
    return clamped_int(value, -INT32_MAX - 1, INT32_MAX, INT32_MAX)


def uint16(value: float) -> int:
    """A uint16_t field (UINT16_MAX when not finite)."""
    return clamped_int(value, 0, UINT16_MAX, UINT16_MAX)


def _float32(value: float) -> float:
    return math.copysign(math.inf, value) if abs(value) > FLOAT32_MAX else value


def fit_float32(msg: MAVLink_message) -> None:
    """Make every float field of ``msg`` packable: finite values beyond float32's range become ±inf."""
    for name, kind in zip(msg.fieldnames, msg.fieldtypes, strict=True):
        if kind == "float":
            value = getattr(msg, name)
            setattr(msg, name, [_float32(v) for v in value] if isinstance(value, list) else _float32(value))
