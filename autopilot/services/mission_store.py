"""The vehicle's stored lists, one per :class:`~.mission_items.MissionType` (mission, fence, rally).

Each list holds validated items only (:func:`~.mission_items.first_rejection`) and is persisted in the
state folder as ``<type>.json`` (``mission.json``, ``fence.json``, ``rally.json``):
``{"items": [...]}``, NaN as null, rewritten atomically (:func:`~.statefile.save_json`) on every change.
On start a file with any invalid item is ignored whole, with a warning. The store keeps items only:
which mission item is current belongs to the flight logic that flies them.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Sequence
from pathlib import Path

from autopilot.services.mission_items import MissionType, first_rejection
from autopilot.services.statefile import save_json
from autopilot.topics import MissionItem

logger = logging.getLogger(__name__)

MAX_ITEMS = 500
"""Items each list can hold."""

Items = tuple[MissionItem, ...]


def _to_json(x: float) -> float | None:
    return None if math.isnan(x) else x


def _from_json(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _item_to_dict(item: MissionItem) -> dict:
    return {
        "seq": item.seq, "command": item.command, "frame": item.frame,
        "params": [_to_json(p) for p in item.params], "lat_deg": _to_json(item.lat_deg),
        "lon_deg": _to_json(item.lon_deg), "alt_m": _to_json(item.alt_m), "alt_relative": item.alt_relative,
        "autocontinue": item.autocontinue,
    }


def _item_from_dict(d: dict) -> MissionItem:
    p1, p2, p3, p4 = (_from_json(p) for p in d["params"])
    return MissionItem(
        seq=int(d["seq"]), command=int(d["command"]), frame=int(d["frame"]), params=(p1, p2, p3, p4),
        lat_deg=_from_json(d["lat_deg"]), lon_deg=_from_json(d["lon_deg"]), alt_m=_from_json(d["alt_m"]),
        alt_relative=bool(d["alt_relative"]), autocontinue=bool(d["autocontinue"]),
    )


class MissionStore:
    """The mission, the fence and the rally points: validated items per type, each in its own file."""

    def __init__(self, state_dir: Path | None = None, max_items: int = MAX_ITEMS) -> None:
        self.max_items = max_items
        self._state_dir = state_dir
        self._items: dict[MissionType, Items] = {t: () for t in MissionType}
        self._listeners: dict[MissionType, list[Callable[[Items], None]]] = {t: [] for t in MissionType}
        self.save_error: str | None = None
        """Why the last save failed (None: saved, or nowhere to save)."""
        if state_dir is not None:
            for mission_type in MissionType:
                self._load(mission_type)

    def items(self, mission_type: MissionType) -> Items:
        """The items of one list, item k at index k."""
        return self._items[mission_type]

    def add_listener(self, mission_type: MissionType, listener: Callable[[Items], None]) -> None:
        """Call ``listener(items)`` after every change of the ``mission_type`` list (upload or clear)."""
        self._listeners[mission_type].append(listener)

    def replace(self, mission_type: MissionType, items: Sequence[MissionItem]) -> None:
        """Make ``items`` the ``mission_type`` list; ValueError if they do not form a valid one."""
        problem = self._problem(mission_type, items)
        if problem is not None:
            raise ValueError(problem)
        self._items[mission_type] = tuple(items)
        self._save(mission_type)
        for listener in self._listeners[mission_type]:
            try:
                listener(self._items[mission_type])
            except Exception:
                logger.exception("%s listener failed", mission_type.label)

    def clear(self, mission_type: MissionType) -> None:
        """Remove every item of one list."""
        self.replace(mission_type, ())

    def path(self, mission_type: MissionType) -> Path | None:
        """Where the ``mission_type`` list is kept (None without a state folder)."""
        return None if self._state_dir is None else self._state_dir / f"{mission_type.label}.json"

    def _problem(self, mission_type: MissionType, items: Sequence[MissionItem]) -> str | None:
        if len(items) > self.max_items:
            return f"{len(items)} items, at most {self.max_items} fit"
        rejection = first_rejection(mission_type, items)
        return None if rejection is None else str(rejection)

    def _load(self, mission_type: MissionType) -> None:
        path = self.path(mission_type)
        assert path is not None
        try:
            items = [_item_from_dict(d) for d in json.loads(path.read_text())["items"]]
        except FileNotFoundError:
            return
        except (OSError, ValueError, KeyError, TypeError) as exc:
            logger.warning("%s unreadable, starting without a %s: %s", path, mission_type.label, exc)
            return
        if (problem := self._problem(mission_type, items)) is not None:
            logger.warning("%s ignored: %s", path, problem)
            return
        self._items[mission_type] = tuple(items)

    def _save(self, mission_type: MissionType) -> None:
        """Write one list (:func:`save_json`); why it failed goes into :attr:`save_error`."""
        path = self.path(mission_type)
        if path is None:
            return
        items = [_item_to_dict(item) for item in self._items[mission_type]]
        self.save_error = save_json(path, {"items": items}, mission_type.label)
