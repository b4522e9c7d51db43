"""A campaign spec (TOML, shared/CONTRACT.md "Campaigns"): what to fly, checked whole before anything flies.

    name = "robustness"
    timeout_s = 300                        # wall-clock limit of one flight (default 300)
    controllers = ["mpc", "pid"]           # flightkit.controllers names, "all" (every one), or tables:
    # [[controllers]]  name = "mpc-1x"  controller = "mpc"  params = { LMPC_Q_POS_XY = 40 }
    #                  params_file = "bench/tuned/mpc.params"   (passed as autopilot --params)
    seeds = [0, 1, 2]                      # or { from = 0, count = 30 }
    [mission]                              # a gcs fly-* command and its flags, dashes as underscores
    command = "fly-square"
    side = 10
    [[conditions]]
    name = "heavy-windy"
    sitl = { mass_scale = 1.2, wind = "3,0,0", no_noise = false }   # sitl flags
    params = { EKF_TAU_POS = 0 }                                    # autopilot parameters
    [[conditions]]
    name = "random"
    sitl = { mass_scale = { uniform = [0.8, 1.2] }, wind = [{ normal = [0, 1], bounds = [-3, 3] }, 0, 0] }
    [[conditions]]
    name = "north"
    mission = { axis = "north", size = 2 }                          # the mission's flags, for this one

A sitl value or a condition's parameter may be a distribution: ``{ uniform = [LOW, HIGH] }``,
``{ normal = [MEAN, STD], bounds = [LOW, HIGH] }`` (truncated to the bounds) or ``{ choice = [A, B,
...] }``; a list is a comma-joined flag (``wind``) whose elements may be distributions. Each is drawn
from a generator seeded by (seed, condition, key), so every controller of a seed meets the same draw
and a rerun draws it again. The mission starts at vehicle time :data:`CAMPAIGN_START_AT_S` unless
``start_at`` says otherwise (docs/results.md, "Ground time"), and writes no figures unless
``no_plots = false`` (the report plots the campaign).

A bad key is one line that names it (:class:`SpecError`); :func:`campaign.flights.plan` then checks
every flight against the programs themselves, before any flies.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import truncnorm

from flightkit.controllers import controller_names

Scalar = bool | int | float | str
CAMPAIGN_START_AT_S = 20
"""The campaign's ``gcs fly-* --start-at`` (vehicle s) unless a spec sets ``start_at``: flystack's.
8 s was the earliest that kept one seed one flight (docs/results.md, "Ground time") until the
compiled plant made the ground run faster: a tuning flight's start was then acknowledged at 8.52 s."""
DEFAULT_TIMEOUT_S = 300.0
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
"""Controller and condition names: they name folders (runs/<condition>/<controller>/<seed>/)."""
CAMPAIGN_SITL_FLAGS = {
    "listen": "set by the launcher", "seed": "set by seeds", "speed": "set by the campaign (unthrottled)",
}
CAMPAIGN_GCS_FLAGS = {
    "connect": "set by the launcher", "out": "set by the campaign (DIR/runs/...)", "seed": "set by seeds",
    "controller": "set by controllers", "timeout": "set by timeout_s",
}
CAMPAIGN_PARAMS = {"CTRL_TYPE": "set by controllers"}
TOP_KEYS = ("name", "timeout_s", "controllers", "seeds", "mission", "conditions")
EVERY_CONTROLLER = "all"
"""``controllers = "all"``: every controller of flightkit.controllers, in CTRL_TYPE order (a controller
registered later joins the campaign with no change to the spec)."""


class SpecError(ValueError):
    """A spec that cannot be flown: ``KEY: reason`` (the key as a path, e.g. ``conditions[1].sitl.wind``)."""


def fail(key: str, reason: str) -> SpecError:
    """The SpecError of ``key`` (a path such as ``conditions[1].sitl.wind``; empty: the whole spec)."""
    return SpecError(f"{key}: {reason}" if key else reason)


# ------------------------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Distribution:
    """A value drawn per flight: ``uniform`` (low, high), ``normal`` (mean, std, low, high), ``choice``."""

    kind: str
    args: tuple[Scalar, ...]

    def draw(self, rng: np.random.Generator) -> Scalar:
        """One value from ``rng``."""
        if self.kind == "uniform":
            low, high = self.args
            return float(rng.uniform(low, high))
        if self.kind == "normal":
            mean, std, low, high = (float(a) for a in self.args)
            return float(truncnorm.rvs((low - mean) / std, (high - mean) / std, mean, std, random_state=rng))
        return self.args[int(rng.integers(len(self.args)))]


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _pair(key: str, value: Any, what: str) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2 and all(_number(v) for v in value)):
        raise fail(key, f"{what} must be two numbers [A, B]")
    return float(value[0]), float(value[1])


def _distribution(key: str, table: dict[str, Any]) -> Distribution:
    kinds = [k for k in ("uniform", "normal", "choice") if k in table]
    extra = set(table) - {"uniform", "normal", "choice", "bounds"}
    if len(kinds) != 1 or extra or ("bounds" in table) != (kinds == ["normal"]):
        raise fail(key, "a distribution is { uniform = [LOW, HIGH] }, { normal = [MEAN, STD], bounds = "
                    "[LOW, HIGH] } or { choice = [A, B, ...] }")
    kind = kinds[0]
    if kind == "uniform":
        low, high = _pair(f"{key}.uniform", table["uniform"], "uniform")
        if not low < high:
            raise fail(f"{key}.uniform", f"needs LOW < HIGH, got [{low:g}, {high:g}]")
        return Distribution(kind, (low, high))
    if kind == "normal":
        mean, std = _pair(f"{key}.normal", table["normal"], "normal")
        low, high = _pair(f"{key}.bounds", table["bounds"], "bounds")
        if std <= 0 or not low < high or not low <= mean <= high:
            raise fail(key, f"normal needs STD > 0 and LOW <= MEAN <= HIGH, got [{mean:g}, {std:g}] within "
                        f"[{low:g}, {high:g}]")
        return Distribution(kind, (mean, std, low, high))
    values = table["choice"]
    if not (isinstance(values, list) and values and all(_scalar(v) for v in values)):
        raise fail(f"{key}.choice", "must be a non-empty list of numbers, strings or booleans")
    return Distribution(kind, tuple(values))


def _scalar(value: Any) -> bool:
    return isinstance(value, bool | str) or _number(value)


Value = Scalar | Distribution | list["Scalar | Distribution"]


def _value(key: str, raw: Any, allow_list: bool) -> Value:
    """A spec value: a scalar, a distribution, or (``allow_list``) a list of either."""
    if _scalar(raw):
        return raw
    if isinstance(raw, dict):
        return _distribution(key, raw)
    if allow_list and isinstance(raw, list) and raw:
        return [_value(f"{key}[{i}]", item, False) for i, item in enumerate(raw)]  # type: ignore[misc]
    lists = " or a list of them" if allow_list else ""
    raise fail(key, f"must be a number, a string, a boolean, a distribution{lists}")


# ------------------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class ControllerSpec:
    """One column of the campaign: an autopilot controller, possibly with other parameters."""

    name: str
    controller: str
    params_file: Path | None = None
    params: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class ConditionSpec:
    """One condition: sitl flags and autopilot parameters (each a value or a distribution), and
    ``[mission]`` flags of its own (in place of the spec's, or added to them)."""

    name: str
    sitl: tuple[tuple[str, Value], ...] = ()
    params: tuple[tuple[str, Value], ...] = ()
    mission: tuple[tuple[str, Scalar], ...] = ()


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed spec (not yet checked against the programs: :func:`plan` does that)."""

    name: str
    controllers: tuple[ControllerSpec, ...]
    seeds: tuple[int, ...]
    mission_command: str
    mission: tuple[tuple[str, Scalar], ...]
    conditions: tuple[ConditionSpec, ...]
    timeout_s: float


def _table(key: str, raw: Any) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise fail(key, "must be a table")
    return raw


def _known(key: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
    for name in table:
        if name not in allowed:
            where = f"{key}.{name}" if key else name
            raise fail(where, f"unknown key (expected one of {', '.join(allowed)})")


def _name(key: str, raw: Any) -> str:
    if not isinstance(raw, str) or not NAME.match(raw):
        raise fail(key, f"{raw!r} is not a name (letters, digits, . _ + -; it names a folder)")
    return raw


def _flag_table(key: str, raw: Any, owned: dict[str, str], allow_list: bool) -> tuple[tuple[str, Value], ...]:
    table = _table(key, raw)
    out = []
    for name, value in table.items():
        if name in owned:
            raise fail(f"{key}.{name}", owned[name])
        out.append((name, _value(f"{key}.{name}", value, allow_list)))
    return tuple(out)


def _params(key: str, raw: Any, distributions: bool) -> tuple[tuple[str, Any], ...]:
    table = _table(key, raw)
    out = []
    for name, value in table.items():
        if name in CAMPAIGN_PARAMS:
            raise fail(f"{key}.{name}", CAMPAIGN_PARAMS[name])
        parsed = _value(f"{key}.{name}", value, False) if distributions else value
        if not (isinstance(parsed, Distribution) or _number(parsed)):
            raise fail(f"{key}.{name}", "must be a number" + (" or a distribution" if distributions else ""))
        out.append((name, parsed))
    return tuple(out)


def _controllers(raw: Any) -> tuple[ControllerSpec, ...]:
    if raw == EVERY_CONTROLLER:
        return tuple(ControllerSpec(name, name) for name in controller_names())
    if not isinstance(raw, list) or not raw:
        raise fail("controllers", f"must be {EVERY_CONTROLLER!r} or a non-empty list of names or tables")
    out = []
    for i, item in enumerate(raw):
        key = f"controllers[{i}]"
        if isinstance(item, str):
            out.append(ControllerSpec(_name(key, item), item))
            continue
        table = _table(key, item)
        _known(key, table, ("name", "controller", "params_file", "params"))
        if "name" not in table:
            raise fail(f"{key}.name", "missing")
        name = _name(f"{key}.name", table["name"])
        controller = table.get("controller", name)
        if not isinstance(controller, str):
            raise fail(f"{key}.controller", "must be a string")
        params_file = table.get("params_file")
        if params_file is not None:
            if not isinstance(params_file, str) or not Path(params_file).is_file():
                raise fail(f"{key}.params_file", f"no such file: {params_file!r}")
            params_file = Path(params_file).resolve()
        params = _params(f"{key}.params", table.get("params", {}), False)
        out.append(ControllerSpec(name, controller, params_file, params))
    names = [c.name for c in out]
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise fail("controllers", f"name {dup[0]!r} given twice")
    return tuple(out)


def _seeds(raw: Any) -> tuple[int, ...]:
    def seed(key: str, value: Any) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise fail(key, f"{value!r} is not a whole number >= 0")
        return value

    if isinstance(raw, dict):
        _known("seeds", raw, ("from", "count"))
        first = seed("seeds.from", raw.get("from", 0))
        count = seed("seeds.count", raw.get("count"))
        if count < 1:
            raise fail("seeds.count", "must be >= 1")
        return tuple(range(first, first + count))
    if not isinstance(raw, list) or not raw:
        raise fail("seeds", "must be a non-empty list of seeds or { from = N, count = M }")
    seeds = tuple(seed(f"seeds[{i}]", v) for i, v in enumerate(raw))
    if len(set(seeds)) != len(seeds):
        raise fail("seeds", "a seed is listed twice")
    return seeds


def _mission(raw: Any) -> tuple[str, tuple[tuple[str, Scalar], ...]]:
    table = dict(_table("mission", raw))
    command = table.pop("command", "fly-square")
    if not isinstance(command, str) or not command.startswith("fly-"):
        raise fail("mission.command", f"{command!r} is not a gcs fly-* command")
    flags: dict[str, Scalar] = {"start_at": CAMPAIGN_START_AT_S, "no_plots": True}
    flags.update(_mission_flags("mission", table))
    return command, tuple(flags.items())


def _mission_flags(key: str, table: dict[str, Any]) -> dict[str, Scalar]:
    """The gcs flags of a mission table (``key``: where it is, for the errors)."""
    flags: dict[str, Scalar] = {}
    for name, value in table.items():
        if name in CAMPAIGN_GCS_FLAGS:
            raise fail(f"{key}.{name}", CAMPAIGN_GCS_FLAGS[name])
        if name == "command":
            raise fail(f"{key}.{name}", "the command is the spec's [mission] command, one per campaign")
        if not _scalar(value):
            raise fail(f"{key}.{name}", "must be a number, a string or a boolean")
        flags[name] = value
    return flags


def _conditions(raw: Any) -> tuple[ConditionSpec, ...]:
    if raw is None:
        return (ConditionSpec("nominal"),)
    if not isinstance(raw, list) or not raw:
        raise fail("conditions", "must be a non-empty list of tables ([[conditions]])")
    out = []
    for i, item in enumerate(raw):
        key = f"conditions[{i}]"
        table = _table(key, item)
        _known(key, table, ("name", "sitl", "params", "mission"))
        if "name" not in table:
            raise fail(f"{key}.name", "missing")
        out.append(ConditionSpec(
            _name(f"{key}.name", table["name"]),
            _flag_table(f"{key}.sitl", table.get("sitl", {}), CAMPAIGN_SITL_FLAGS, True),
            _params(f"{key}.params", table.get("params", {}), True),
            tuple(_mission_flags(f"{key}.mission", _table(f"{key}.mission", table.get("mission", {})))
                  .items()),
        ))
    names = [c.name for c in out]
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise fail("conditions", f"name {dup[0]!r} given twice")
    return tuple(out)


def parse_spec(text: str) -> CampaignSpec:
    """The spec in ``text`` (TOML); :class:`SpecError` naming the first bad key."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise fail("", f"not TOML: {exc}") from None
    _known("", raw, TOP_KEYS)
    for key in ("name", "controllers", "seeds"):
        if key not in raw:
            raise fail(key, "missing")
    timeout_s = raw.get("timeout_s", DEFAULT_TIMEOUT_S)
    if not _number(timeout_s) or timeout_s <= 0:
        raise fail("timeout_s", f"{timeout_s!r} is not a number of seconds > 0")
    command, mission = _mission(raw.get("mission", {}))
    return CampaignSpec(
        name=_name("name", raw["name"]),
        controllers=_controllers(raw["controllers"]),
        seeds=_seeds(raw["seeds"]),
        mission_command=command,
        mission=mission,
        conditions=_conditions(raw.get("conditions")),
        timeout_s=float(timeout_s),
    )


def load_spec(path: Path) -> CampaignSpec:
    """The spec in the file ``path``; :class:`SpecError` if it cannot be read or is not a spec."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise SpecError(f"cannot read it: {exc.strerror or exc}") from None
    return parse_spec(text)
