"""A campaign spec (TOML, shared/CONTRACT.md "Campaigns"): what to fly, checked whole before anything flies.

    name = "robustness"
    timeout_s = 300                        # wall-clock limit of one flight (default 300)
    controllers = ["mpc", "pid"]           # autopilot --controller names, or tables:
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

A sitl value or a condition's parameter may be a distribution: ``{ uniform = [LOW, HIGH] }``,
``{ normal = [MEAN, STD], bounds = [LOW, HIGH] }`` (truncated to the bounds) or ``{ choice = [A, B,
...] }``; a list is a comma-joined flag (``wind``) whose elements may be distributions. Each is drawn
from a generator seeded by (seed, condition, key), so every controller of a seed meets the same draw
and a rerun draws it again. The mission starts at vehicle time :data:`CAMPAIGN_START_AT_S` unless
``start_at`` says otherwise (docs/results.md, "Ground time"), and writes no figures unless
``no_plots = false`` (the report plots the campaign).

Every flight's command lines go through the programs' own parsers (:mod:`campaign.programs`) and its
parameters through the autopilot's parameter checks while the spec is read: a bad key is one line
that names it (:class:`SpecError`), before any flight.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import truncnorm

from campaign.programs import (
    ArgumentsRefused,
    autopilot_controllers,
    autopilot_option,
    gcs_options,
    parse_gcs,
    parse_sitl,
    sitl_options,
)
from launcher.params import param_refusal

Scalar = bool | int | float | str
CAMPAIGN_START_AT_S = 8
"""The campaign's ``gcs fly-* --start-at`` (vehicle s): the earliest whole second with the ground
station's setup safely done before its arming at S − 1.5 s (docs/results.md, "Ground time")."""
DEFAULT_TIMEOUT_S = 300.0
STACK_SPEED = 0.0
"""The plant's ``--speed`` in a campaign: unthrottled lockstep (the launcher's default)."""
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


class SpecError(ValueError):
    """A spec that cannot be flown: ``KEY: reason`` (the key as a path, e.g. ``conditions[1].sitl.wind``)."""


def _fail(key: str, reason: str) -> SpecError:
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


def _rng(seed: int, condition: str, key: str) -> np.random.Generator:
    """The generator of one (seed, condition, key): independent of the controller and of the order."""
    words = np.frombuffer(hashlib.sha256(f"{condition}\0{key}".encode()).digest(), dtype=np.uint32)
    return np.random.default_rng(np.random.SeedSequence([seed, *words.tolist()]))


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _pair(key: str, value: Any, what: str) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2 and all(_number(v) for v in value)):
        raise _fail(key, f"{what} must be two numbers [A, B]")
    return float(value[0]), float(value[1])


def _distribution(key: str, table: dict[str, Any]) -> Distribution:
    kinds = [k for k in ("uniform", "normal", "choice") if k in table]
    extra = set(table) - {"uniform", "normal", "choice", "bounds"}
    if len(kinds) != 1 or extra or ("bounds" in table) != (kinds == ["normal"]):
        raise _fail(key, "a distribution is { uniform = [LOW, HIGH] }, { normal = [MEAN, STD], bounds = "
                    "[LOW, HIGH] } or { choice = [A, B, ...] }")
    kind = kinds[0]
    if kind == "uniform":
        low, high = _pair(f"{key}.uniform", table["uniform"], "uniform")
        if not low < high:
            raise _fail(f"{key}.uniform", f"needs LOW < HIGH, got [{low:g}, {high:g}]")
        return Distribution(kind, (low, high))
    if kind == "normal":
        mean, std = _pair(f"{key}.normal", table["normal"], "normal")
        low, high = _pair(f"{key}.bounds", table["bounds"], "bounds")
        if std <= 0 or not low < high or not low <= mean <= high:
            raise _fail(key, f"normal needs STD > 0 and LOW <= MEAN <= HIGH, got [{mean:g}, {std:g}] within "
                        f"[{low:g}, {high:g}]")
        return Distribution(kind, (mean, std, low, high))
    values = table["choice"]
    if not (isinstance(values, list) and values and all(_scalar(v) for v in values)):
        raise _fail(f"{key}.choice", "must be a non-empty list of numbers, strings or booleans")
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
    raise _fail(key, f"must be a number, a string, a boolean, a distribution{lists}")


def _resolve(value: Value, seed: int, condition: str, key: str) -> Scalar | list[Scalar]:
    if isinstance(value, Distribution):
        return value.draw(_rng(seed, condition, key))
    if isinstance(value, list):
        return [_resolve(v, seed, condition, f"{key}[{i}]") for i, v in enumerate(value)]  # type: ignore[misc]
    return value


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
    """One condition: sitl flags and autopilot parameters (each a value or a distribution)."""

    name: str
    sitl: tuple[tuple[str, Value], ...] = ()
    params: tuple[tuple[str, Value], ...] = ()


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


@dataclass(frozen=True)
class Flight:
    """One flight, resolved: everything a worker needs to fly it, in plain values."""

    condition: str
    controller: str  # the spec's name of the column
    controller_type: str  # autopilot --controller
    seed: int
    sitl_args: tuple[str, ...]
    sitl_values: tuple[tuple[str, Scalar], ...]  # every value the plant runs with, defaults included
    params: tuple[tuple[str, float], ...]
    params_file: str | None
    mission_args: tuple[str, ...]  # gcs COMMAND FLAGS, without --out / --connect / --timeout
    timeout_s: float
    settings_hash: str

    @property
    def key(self) -> tuple[str, str, int]:
        """(condition, controller, seed): one row of results.parquet."""
        return self.condition, self.controller, self.seed

    @property
    def run_path(self) -> Path:
        """The run folder under the campaign's ``runs/``."""
        return Path(self.condition) / self.controller / str(self.seed)


def _table(key: str, raw: Any) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise _fail(key, "must be a table")
    return raw


def _known(key: str, table: dict[str, Any], allowed: tuple[str, ...]) -> None:
    for name in table:
        if name not in allowed:
            where = f"{key}.{name}" if key else name
            raise _fail(where, f"unknown key (expected one of {', '.join(allowed)})")


def _name(key: str, raw: Any) -> str:
    if not isinstance(raw, str) or not NAME.match(raw):
        raise _fail(key, f"{raw!r} is not a name (letters, digits, . _ + -; it names a folder)")
    return raw


def _flag_table(key: str, raw: Any, owned: dict[str, str], allow_list: bool) -> tuple[tuple[str, Value], ...]:
    table = _table(key, raw)
    out = []
    for name, value in table.items():
        if name in owned:
            raise _fail(f"{key}.{name}", owned[name])
        out.append((name, _value(f"{key}.{name}", value, allow_list)))
    return tuple(out)


def _params(key: str, raw: Any, distributions: bool) -> tuple[tuple[str, Any], ...]:
    table = _table(key, raw)
    out = []
    for name, value in table.items():
        if name in CAMPAIGN_PARAMS:
            raise _fail(f"{key}.{name}", CAMPAIGN_PARAMS[name])
        parsed = _value(f"{key}.{name}", value, False) if distributions else value
        if not (isinstance(parsed, Distribution) or _number(parsed)):
            raise _fail(f"{key}.{name}", "must be a number" + (" or a distribution" if distributions else ""))
        out.append((name, parsed))
    return tuple(out)


def _controllers(raw: Any) -> tuple[ControllerSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise _fail("controllers", "must be a non-empty list of names or tables")
    out = []
    for i, item in enumerate(raw):
        key = f"controllers[{i}]"
        if isinstance(item, str):
            out.append(ControllerSpec(_name(key, item), item))
            continue
        table = _table(key, item)
        _known(key, table, ("name", "controller", "params_file", "params"))
        if "name" not in table:
            raise _fail(f"{key}.name", "missing")
        name = _name(f"{key}.name", table["name"])
        controller = table.get("controller", name)
        if not isinstance(controller, str):
            raise _fail(f"{key}.controller", "must be a string")
        params_file = table.get("params_file")
        if params_file is not None:
            if not isinstance(params_file, str) or not Path(params_file).is_file():
                raise _fail(f"{key}.params_file", f"no such file: {params_file!r}")
            params_file = Path(params_file).resolve()
        params = _params(f"{key}.params", table.get("params", {}), False)
        out.append(ControllerSpec(name, controller, params_file, params))
    names = [c.name for c in out]
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise _fail("controllers", f"name {dup[0]!r} given twice")
    return tuple(out)


def _seeds(raw: Any) -> tuple[int, ...]:
    def seed(key: str, value: Any) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise _fail(key, f"{value!r} is not a whole number >= 0")
        return value

    if isinstance(raw, dict):
        _known("seeds", raw, ("from", "count"))
        first = seed("seeds.from", raw.get("from", 0))
        count = seed("seeds.count", raw.get("count"))
        if count < 1:
            raise _fail("seeds.count", "must be >= 1")
        return tuple(range(first, first + count))
    if not isinstance(raw, list) or not raw:
        raise _fail("seeds", "must be a non-empty list of seeds or { from = N, count = M }")
    seeds = tuple(seed(f"seeds[{i}]", v) for i, v in enumerate(raw))
    if len(set(seeds)) != len(seeds):
        raise _fail("seeds", "a seed is listed twice")
    return seeds


def _mission(raw: Any) -> tuple[str, tuple[tuple[str, Scalar], ...]]:
    table = dict(_table("mission", raw))
    command = table.pop("command", "fly-square")
    if not isinstance(command, str) or not command.startswith("fly-"):
        raise _fail("mission.command", f"{command!r} is not a gcs fly-* command")
    flags: dict[str, Scalar] = {"start_at": CAMPAIGN_START_AT_S, "no_plots": True}
    for name, value in table.items():
        if name in CAMPAIGN_GCS_FLAGS:
            raise _fail(f"mission.{name}", CAMPAIGN_GCS_FLAGS[name])
        if not _scalar(value):
            raise _fail(f"mission.{name}", "must be a number, a string or a boolean")
        flags[name] = value
    return command, tuple(flags.items())


def _conditions(raw: Any) -> tuple[ConditionSpec, ...]:
    if raw is None:
        return (ConditionSpec("nominal"),)
    if not isinstance(raw, list) or not raw:
        raise _fail("conditions", "must be a non-empty list of tables ([[conditions]])")
    out = []
    for i, item in enumerate(raw):
        key = f"conditions[{i}]"
        table = _table(key, item)
        _known(key, table, ("name", "sitl", "params"))
        if "name" not in table:
            raise _fail(f"{key}.name", "missing")
        out.append(ConditionSpec(
            _name(f"{key}.name", table["name"]),
            _flag_table(f"{key}.sitl", table.get("sitl", {}), CAMPAIGN_SITL_FLAGS, True),
            _params(f"{key}.params", table.get("params", {}), True),
        ))
    names = [c.name for c in out]
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise _fail("conditions", f"name {dup[0]!r} given twice")
    return tuple(out)


def parse_spec(text: str) -> CampaignSpec:
    """The spec in ``text`` (TOML); :class:`SpecError` naming the first bad key."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _fail("", f"not TOML: {exc}") from None
    _known("", raw, TOP_KEYS)
    for key in ("name", "controllers", "seeds"):
        if key not in raw:
            raise _fail(key, "missing")
    timeout_s = raw.get("timeout_s", DEFAULT_TIMEOUT_S)
    if not _number(timeout_s) or timeout_s <= 0:
        raise _fail("timeout_s", f"{timeout_s!r} is not a number of seconds > 0")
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


# ------------------------------------------------------------------------------------- the flights
def _arg(value: Scalar | list[Scalar]) -> str:
    if isinstance(value, list):
        return ",".join(_arg(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def _flag(name: str) -> str:
    """The option of a spec key: ``mass_scale`` → ``--mass-scale``."""
    return "--" + name.replace("_", "-")


def _flags(values: list[tuple[str, Scalar | list[Scalar]]]) -> list[str]:
    """``--flag=value`` per item (``=``: a value may start with a minus), dashes for underscores; True a
    bare ``--flag``, False nothing."""
    argv: list[str] = []
    for name, value in values:
        flag = _flag(name)
        if value is True:
            argv.append(flag)
        elif value is not False:
            argv.append(f"{flag}={_arg(value)}")
    return argv


def _refused_key(prefix: str, names: list[str], reason: str) -> str:
    """The spec key a parser's reason is about (its ``--flag``), else ``prefix``."""
    for flag in re.findall(r"--([a-z0-9][a-z0-9-]*)", reason):
        if (name := flag.replace("-", "_")) in names:
            return f"{prefix}.{name}"
    return prefix


def _column_value(value: Any) -> Scalar:
    """A parsed sitl value as a results column: numbers and flags as they are, the rest as text."""
    if isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, tuple):
        return ",".join(_arg(v) for v in value)
    if hasattr(value, "__dataclass_fields__"):
        return ",".join(_arg(getattr(value, f)) for f in value.__dataclass_fields__)
    return str(value)


def _at_seed(values: tuple[tuple[str, Value], ...], seed: int) -> str:
    """`` (seed N)`` where a value is drawn (the reason then holds for that seed's draw), else nothing."""
    drawn = any(isinstance(e, Distribution) for _, v in values for e in (v if isinstance(v, list) else [v]))
    return f" (seed {seed})" if drawn else ""


def _file_digest(path: Path | None) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None else None


def plan(spec: CampaignSpec) -> list[Flight]:
    """Every flight of ``spec`` (conditions × seeds × controllers), each checked by the programs' own
    parsers and the autopilot's parameter checks; :class:`SpecError` naming the key otherwise."""
    accepted = autopilot_controllers()
    for i, c in enumerate(spec.controllers):
        key = f"controllers[{i}]"
        if c.controller not in accepted:
            raise _fail(key, f"unknown controller {c.controller!r} (autopilot --controller takes "
                        f"{', '.join(accepted)})")
        if c.params_file is not None and not autopilot_option("--params"):
            raise _fail(f"{key}.params_file", "this autopilot has no --params option")
        for name, value in c.params:
            if (reason := param_refusal(name, value)) is not None:
                raise _fail(f"{key}.params.{name}", reason)
    options = gcs_options(spec.mission_command)
    if options is None:
        raise _fail("mission.command", f"gcs has no command {spec.mission_command!r}")
    for name, _ in spec.mission:
        if _flag(name) not in options:
            raise _fail(f"mission.{name}", f"gcs {spec.mission_command} has no option {_flag(name)}")
    for ci, condition in enumerate(spec.conditions):
        for name, _ in condition.sitl:
            if _flag(name) not in sitl_options():
                raise _fail(f"conditions[{ci}].sitl.{name}", f"sitl has no option {_flag(name)}")
    mission = [spec.mission_command, *_flags(list(spec.mission))]
    try:
        parse_gcs(mission)
    except ArgumentsRefused as exc:
        raise _fail(_refused_key("mission", [n for n, _ in spec.mission], str(exc)), str(exc)) from None
    for i, c in enumerate(spec.controllers):
        try:
            parse_gcs([*mission, "--controller", c.controller])
        except ArgumentsRefused as exc:
            raise _fail(f"controllers[{i}]", f"gcs {spec.mission_command}: {exc}") from None
    digests = {c.name: _file_digest(c.params_file) for c in spec.controllers}
    sitl_cache: dict[tuple[str, ...], tuple[tuple[str, Scalar], ...]] = {}
    flights = []
    for ci, condition in enumerate(spec.conditions):
        ckey = f"conditions[{ci}]"
        for seed in spec.seeds:
            sitl = [(n, _resolve(v, seed, condition.name, f"sitl.{n}")) for n, v in condition.sitl]
            sitl_args = tuple(_flags(sitl))
            if sitl_args not in sitl_cache:
                try:
                    parsed = parse_sitl(["--speed", str(STACK_SPEED), "--seed", str(seed), *sitl_args])
                except ArgumentsRefused as exc:
                    key = _refused_key(f"{ckey}.sitl", [n for n, _ in condition.sitl], str(exc))
                    raise _fail(key, f"{exc}{_at_seed(condition.sitl, seed)}") from None
                sitl_cache[sitl_args] = tuple(
                    (n, _column_value(v)) for n, v in parsed.items() if n not in ("listen", "seed", "verbose")
                )
            drawn = {n: _resolve(v, seed, condition.name, f"params.{n}") for n, v in condition.params}
            for name, value in drawn.items():
                if (reason := param_refusal(name, value)) is not None:  # type: ignore[arg-type]
                    raise _fail(f"{ckey}.params.{name}", f"{reason}{_at_seed(condition.params, seed)}")
            for c in spec.controllers:
                if clash := sorted(set(drawn) & {n for n, _ in c.params}):
                    raise _fail(f"{ckey}.params.{clash[0]}", f"also set by controller {c.name!r}")
                params = tuple(sorted({**dict(c.params), **drawn}.items()))
                mission_args = (*mission, "--controller", c.controller, "--seed", str(seed))
                settings = {"controller": c.controller, "seed": seed, "sitl": sitl_args, "params": params,
                            "params_file": digests[c.name], "mission": mission_args}
                digest = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
                flights.append(Flight(
                    condition=condition.name, controller=c.name, controller_type=c.controller, seed=seed,
                    sitl_args=sitl_args, sitl_values=sitl_cache[sitl_args], params=params,  # type: ignore[arg-type]
                    params_file=str(c.params_file) if c.params_file is not None else None,
                    mission_args=mission_args, timeout_s=spec.timeout_s, settings_hash=digest,
                ))
    return flights
