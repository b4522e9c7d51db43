"""QGC WPL 110 mission files (the text format QGroundControl and MAVProxy read and write).

One header line ``QGC WPL 110``, then one tab-separated line per item:
``index current frame command p1 p2 p3 p4 x y z autocontinue`` with x/y in degrees (global frames) or
metres (local frames). Every line is a mission item, numbered 0…n-1 (home is not a line of its own).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from gcs.client.mission import MissionItem, xy_scale

HEADER = "QGC WPL 110"
FIELDS = 12


class WplError(ValueError):
    """A malformed mission file; the message names the line."""


def format_wpl(items: Sequence[MissionItem]) -> str:
    """The file text for ``items``."""
    lines = [HEADER]
    for seq, it in enumerate(items):
        scale = xy_scale(it.frame)
        numbers = [repr(float(p)) for p in it.params]
        position = [f"{it.x / scale:.8f}", f"{it.y / scale:.8f}", repr(float(it.z))]
        head = [str(seq), "0", str(it.frame), str(it.command)]
        lines.append("\t".join([*head, *numbers, *position, str(int(it.autocontinue))]))
    return "\n".join(lines) + "\n"


def parse_wpl(text: str, source: str = "<text>") -> list[MissionItem]:
    """Parse file text; :class:`WplError` naming ``source`` and the line on any malformed line."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise WplError(f"{source}:1: not a mission file (first line must be {HEADER!r})")
    items = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != FIELDS:
            raise WplError(f"{source}:{number}: expected {FIELDS} fields, found {len(fields)}")
        try:
            index, _current, frame, command = (int(f) for f in fields[:4])
            params = tuple(float(f) for f in fields[4:8])
            x, y, z = (float(f) for f in fields[8:11])
            autocontinue = int(fields[11])
        except ValueError:
            raise WplError(f"{source}:{number}: a field is not a number") from None
        if index != len(items):
            raise WplError(f"{source}:{number}: item index {index}, expected {len(items)}")
        scale = xy_scale(frame)
        xy = (round(x * scale), round(y * scale))
        items.append(MissionItem(command, frame, params, *xy, z, bool(autocontinue)))  # type: ignore[arg-type]
    return items


def read_wpl(path: Path) -> list[MissionItem]:
    """Read a mission file; :class:`WplError` if it cannot be read or parsed."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise WplError(f"{path}: cannot read: {exc.strerror}") from None
    return parse_wpl(text, str(path))


def write_wpl(path: Path, items: Sequence[MissionItem]) -> None:
    """Write a mission file."""
    path.write_text(format_wpl(items))
