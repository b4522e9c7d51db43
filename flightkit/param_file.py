"""Parameter files: QGroundControl's ``.params`` format and MAVProxy's ``NAME VALUE`` lines.

QGroundControl writes one parameter per line, tab-separated, ``#`` comments above::

    # Vehicle-Id Component-Id Name Value Type
    1	1	LMPC_Q_POS_XY	200	9

(Type is MAV_PARAM_TYPE: 6 INT32, 9 REAL32.) MAVProxy's ``param save`` writes ``NAME VALUE`` lines.
:func:`read_param_file` reads either; :func:`write_param_file` writes QGroundControl's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


class ParamFileError(ValueError):
    """A parameter file that cannot be read; the message names the file and line."""


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParamFileError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ParamFileError(f"{where}: {text!r} is not a finite number")
    return value


def read_param_file(path: Path) -> dict[str, float]:
    """Every ``NAME -> value`` of a QGroundControl ``.params`` or MAVProxy parameter file, in file order.

    Raises :class:`ParamFileError` for an unreadable file, a malformed line or a name given twice."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamFileError(f"{path}: cannot read: {exc}") from None
    values: dict[str, float] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{path}:{number}"
        fields = line.replace(",", " ").split()  # MAVProxy also takes NAME,VALUE
        if len(fields) == 5:  # QGroundControl: vehicle, component, name, value, type
            name, value_text = fields[2], fields[3]
        elif len(fields) == 2:  # MAVProxy: name, value
            name, value_text = fields
        else:
            raise ParamFileError(f"{where}: expected 'NAME VALUE' or QGroundControl's 5 columns: {line!r}")
        if name in values:
            raise ParamFileError(f"{where}: {name} given twice")
        values[name] = _number(value_text, where)
    return values


def write_param_file(
    path: Path, values: Mapping[str, float], int_names: frozenset[str] = frozenset(),
    system_id: int = 1, component_id: int = 1, comment: str = "",
) -> None:
    """Write ``values`` as QGroundControl's ``.params`` (``int_names`` typed INT32, the rest REAL32)."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append("# Vehicle-Id Component-Id Name Value Type")
    for name, value in values.items():
        is_int = name in int_names
        shown = str(int(value)) if is_int else repr(float(value))
        kind = MAV_PARAM_TYPE_INT32 if is_int else MAV_PARAM_TYPE_REAL32
        lines.append(f"{system_id}\t{component_id}\t{name}\t{shown}\t{kind}")
    path.write_text("\n".join(lines) + "\n")
