"""Parameters: the store (values, range checks, persistence) and the MAVLink parameter protocol server.

:class:`ParamStore` holds one value per :class:`~autopilot.paramspec.ParamSpec` (from the config
dataclasses through ``specs_of``), refuses values outside a spec's range or type, tells listeners of
every change and persists the values that differ from their defaults to ``<state-dir>/params.json``
(read on start; written atomically 0.3 s after the last change, at most 1 s after the first unsaved
one, on a thread of its own, as PX4's parameter autosave: a flood of PARAM_SET cannot slow the loop;
:meth:`ParamStore.flush` at exit).

:class:`ParamServer` answers PARAM_REQUEST_LIST (every PARAM_VALUE, paced, on the requesting link),
PARAM_REQUEST_READ (by index, or by name when the index is -1) and PARAM_SET (broadcast PARAM_VALUE
with the new value, or with the unchanged value plus a STATUSTEXT saying why the value was refused).
A save that fails is broadcast as a STATUSTEXT error; while saves fail, every PARAM_SET also gets it.

Wire encoding of INT32 values: bytewise by default, as PX4 (the integer 3 travels as the float whose
bits are the int32 3, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE): MAVSDK and QGroundControl
decode it for a non-ArduPilot autopilot; C-cast (3 -> 3.0) is the option. PARAM_SET is decoded tolerantly:
for an INT32 parameter a whole float is taken as C-cast and anything else as bytewise bits (MAVSDK
sends bytewise to every autopilot that is not ArduPilot); for |n| < 2**23 the two never collide.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import struct
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from enum import Enum
from pathlib import Path
from types import MappingProxyType

from autopilot.paramspec import ParamSpec
from autopilot.services.links import LinkSet
from autopilot.services.statefile import DebouncedSave
from autopilot.services.statustext import StatusText
from flightkit.transport import MavlinkUdp, mavlink

logger = logging.getLogger(__name__)

PARAMS_FILE = "params.json"
ParamListener = Callable[[str, float], None]
SaveListener = Callable[[str | None], None]


class ParamEncoding(Enum):
    """How an INT32 value travels in the float ``param_value`` field."""

    C_CAST = "c_cast"  # 3 -> 3.0
    BYTEWISE = "bytewise"  # 3 -> the float whose bits are the int32 3

    @property
    def capability(self) -> int:
        """The MAV_PROTOCOL_CAPABILITY bit announcing this encoding in AUTOPILOT_VERSION."""
        if self is ParamEncoding.C_CAST:
            return mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        return mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE


def _float32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def encode_value(spec: ParamSpec, value: float, encoding: ParamEncoding) -> float:
    """The ``param_value`` field for ``value`` of ``spec``."""
    if spec.param_type == "REAL32" or encoding is ParamEncoding.C_CAST:
        return float(value)
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


FLOAT32_MIN_NORMAL = 2.0**-126  # bytewise, a small non-negative int32 is a float below this


def decode_value(spec: ParamSpec, wire: float) -> float:
    """The value a PARAM_SET ``param_value`` means for ``spec`` (see the module docstring).

    A REAL32 value that is a bound rounded to float32 is taken as that bound, so a ground station can
    always set a parameter to its exact minimum or maximum.
    """
    if spec.param_type == "REAL32":
        for bound in (spec.min_value, spec.max_value):
            if wire != bound and _float32(bound) == wire:
                return bound
        return wire
    if math.isfinite(wire) and wire.is_integer():
        return wire
    bits = float(struct.unpack("<i", struct.pack("<f", wire))[0])
    # bytewise, an int32 0 < n < 2**23 is a subnormal float and -2**23 < n < 0 a NaN
    bytewise = math.isnan(wire) or 0.0 < abs(wire) < FLOAT32_MIN_NORMAL
    return bits if bytewise or spec.accepts(bits) else wire


class ParamStore:
    """Current values of a fixed parameter set; index order is the order of ``specs``."""

    def __init__(self, specs: Iterable[ParamSpec], state_dir: Path | None = None) -> None:
        self.specs: tuple[ParamSpec, ...] = tuple(specs)
        self._index = {spec.name: i for i, spec in enumerate(self.specs)}
        if len(self._index) != len(self.specs):
            names = [spec.name for spec in self.specs]
            raise ValueError(f"duplicate parameter names: {sorted({n for n in names if names.count(n) > 1})}")
        self._values: dict[str, float] = {spec.name: self._typed(spec, spec.default) for spec in self.specs}
        self._listeners: list[ParamListener] = []
        self._save_listeners: list[SaveListener] = []
        self._path = state_dir / PARAMS_FILE if state_dir is not None else None
        self.save_error: str | None = None
        """Why the last save failed (None: saved, or nowhere to save)."""
        self._saver: DebouncedSave | None = None
        if self._path is not None:
            self._load()
            self._saver = DebouncedSave(
                self._path, "parameters", self._changed_values, self._on_saved, sort_keys=True
            )

    def __len__(self) -> int:
        return len(self.specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def spec(self, name: str) -> ParamSpec:
        """The spec of ``name`` (KeyError if unknown)."""
        return self.specs[self._index[name]]

    def index(self, name: str) -> int:
        """The index of ``name`` in PARAM_VALUE (KeyError if unknown)."""
        return self._index[name]

    def get(self, name: str) -> float:
        """Current value of ``name`` (an int for INT32 parameters); KeyError if unknown."""
        return self._values[name]

    def values(self) -> Mapping[str, float]:
        """Read-only live view of every value by name (for ``paramspec.config_from_values``)."""
        return MappingProxyType(self._values)

    def add_listener(self, listener: ParamListener) -> None:
        """Call ``listener(name, new_value)`` after every change of a value."""
        self._listeners.append(listener)

    def add_save_listener(self, listener: SaveListener) -> None:
        """Call ``listener(error)`` after every save: None when saved, else the STATUSTEXT saying why not."""
        self._save_listeners.append(listener)

    @property
    def saves(self) -> int:
        """Files written (or tried) since start."""
        return self._saver.writes if self._saver is not None else 0

    def flush(self) -> None:
        """Write what is not saved yet, now (blocking), and stop the saving thread: at exit."""
        if self._saver is not None:
            self._saver.flush()
            self._saver.close()

    def refusal(self, name: str, value: float) -> str | None:
        """Why ``value`` cannot be set for ``name``, or None if it can."""
        if name not in self._index:
            return f"unknown parameter {name}"
        spec = self.spec(name)
        if not math.isfinite(value):
            return f"{name}: {value} is not a finite number"
        if not spec.min_value <= value <= spec.max_value:
            unit = f" {spec.unit}" if spec.unit else ""
            return f"{name}: {value:g} out of range [{spec.min_value:g}, {spec.max_value:g}]{unit}"
        if spec.param_type == "INT32" and not float(value).is_integer():
            return f"{name}: {value:g} is not an integer"
        return None

    def set(self, name: str, value: float) -> bool:
        """Set ``name`` to ``value`` if the spec accepts it; notify listeners and save on a change."""
        reason = self.refusal(name, value)
        if reason is not None:
            logger.warning("parameter refused: %s", reason)
            return False
        typed = self._typed(self.spec(name), value)
        if typed == self._values[name]:
            return True
        self._values[name] = typed
        if self._saver is not None:
            self._saver.schedule()
        for listener in self._listeners:
            try:
                listener(name, typed)
            except Exception:
                logger.exception("parameter listener failed for %s", name)
        return True

    @staticmethod
    def _typed(spec: ParamSpec, value: float) -> float:
        return int(value) if spec.param_type == "INT32" else float(value)

    def _load(self) -> None:
        assert self._path is not None
        try:
            stored = json.loads(self._path.read_text())
        except FileNotFoundError:
            return
        except (OSError, ValueError) as exc:
            logger.warning("%s unreadable, using defaults: %s", self._path, exc)
            return
        if not isinstance(stored, dict):
            logger.warning("%s is not a JSON object, using defaults", self._path)
            return
        for name, value in stored.items():
            if name not in self._index:
                logger.warning("%s: unknown parameter %s ignored", self._path, name)
            elif isinstance(value, bool) or not isinstance(value, int | float):
                logger.warning("%s: %s = %r is not a number, ignored", self._path, name, value)
            elif (reason := self.refusal(name, value)) is not None:
                logger.warning("%s: %s, ignored", self._path, reason)
            else:
                self._values[name] = self._typed(self.spec(name), value)

    def _changed_values(self) -> dict[str, float]:
        """What the file holds: the values that differ from their defaults."""
        return {s.name: self._values[s.name] for s in self.specs if self._values[s.name] != s.default}

    def _on_saved(self, error: str | None) -> None:
        self.save_error = error
        for listener in self._save_listeners:
            listener(error)


class ParamServer:
    """The MAVLink parameter protocol over a :class:`LinkSet` for one :class:`ParamStore`.

    ``send_interval_s`` (wall) paces the PARAM_VALUE stream of a PARAM_REQUEST_LIST; clients that
    miss some re-request them by index (QGroundControl, MAVSDK and MAVProxy all do).
    """

    def __init__(
        self,
        links: LinkSet,
        store: ParamStore,
        statustext: StatusText,
        encoding: ParamEncoding = ParamEncoding.BYTEWISE,
        send_interval_s: float = 0.002,
    ) -> None:
        self.encoding = encoding
        self._links = links
        self._store = store
        self._statustext = statustext
        self._send_interval_s = send_interval_s
        self._pending: deque[tuple[MavlinkUdp, int]] = deque()
        self._pending_set: set[tuple[MavlinkUdp, int]] = set()
        self._sender: asyncio.Task[None] | None = None
        self._setting: str | None = None  # the parameter a PARAM_SET is changing (answered by the handler)
        links.subscribe("PARAM_REQUEST_LIST", self._on_request_list)
        links.subscribe("PARAM_REQUEST_READ", self._on_request_read)
        links.subscribe("PARAM_SET", self._on_set)
        store.add_listener(self._on_change)
        store.add_save_listener(self._on_saved)

    def value_message(self, index: int) -> mavlink.MAVLink_param_value_message:
        """PARAM_VALUE for the parameter at ``index``."""
        spec = self._store.specs[index]
        value = encode_value(spec, self._store.get(spec.name), self.encoding)
        is_int = spec.param_type == "INT32"
        param_type = mavlink.MAV_PARAM_TYPE_INT32 if is_int else mavlink.MAV_PARAM_TYPE_REAL32
        return mavlink.MAVLink_param_value_message(
            spec.name.encode("ascii"), value, param_type, len(self._store), index
        )

    def close(self) -> None:
        """Stop a PARAM_VALUE stream in progress."""
        if self._sender is not None:
            self._sender.cancel()
            self._sender = None

    def _on_request_list(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        for index in range(len(self._store)):
            key = (link, index)
            if key not in self._pending_set:
                self._pending_set.add(key)
                self._pending.append(key)
        if self._sender is None:
            self._sender = asyncio.get_running_loop().create_task(self._send_pending())

    async def _send_pending(self) -> None:
        try:
            while self._pending:
                key = self._pending.popleft()
                self._pending_set.discard(key)
                link, index = key
                self._links.reply(link, self.value_message(index))
                await asyncio.sleep(self._send_interval_s)
        finally:
            self._sender = None

    def _on_request_read(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        if msg.param_index >= 0:
            if msg.param_index >= len(self._store):
                self._statustext.refused(f"no parameter with index {msg.param_index}", link)
                return
            index = msg.param_index
        elif msg.param_id in self._store:
            index = self._store.index(msg.param_id)
        else:
            self._statustext.refused(f"unknown parameter {msg.param_id}", link)
            return
        self._links.reply(link, self.value_message(index))

    def _on_set(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        name = msg.param_id
        if name not in self._store:
            self._statustext.refused(f"unknown parameter {name}", link)
            return
        value = decode_value(self._store.spec(name), msg.param_value)
        reason = self._store.refusal(name, value)
        if reason is None:
            self._setting = name
            try:
                self._store.set(name, value)
            finally:
                self._setting = None
            if self._store.save_error is not None:  # the disk fails: this value will not last either
                self._statustext.refused(self._store.save_error, link, mavlink.MAV_SEVERITY_ERROR)
        else:
            self._statustext.refused(f"refused {reason}", link)
        self._links.send(self.value_message(self._store.index(name)))

    def _on_saved(self, error: str | None) -> None:
        if error is not None:
            self._statustext.refused(error, severity=mavlink.MAV_SEVERITY_ERROR)

    def _on_change(self, name: str, value: float) -> None:
        if name != self._setting:  # changed on board: tell every ground station
            self._links.send(self.value_message(self._store.index(name)))
