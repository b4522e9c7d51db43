"""The flights of a campaign spec: every condition × seed × controller, resolved to plain values and
checked by the programs themselves (:mod:`campaign.programs`) and the autopilot's parameter checks,
before the first one flies.

A drawn value comes from a generator seeded by (seed, condition, key) alone, so every controller of a
seed meets the same draw, in any order and on a rerun. A flight's settings hash covers everything
that makes its flight (controller, seed, plant flags, parameters and the parameter file's content,
mission): the same flight keeps its row, a changed one flies again.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from campaign.programs import (
    ArgumentsRefused,
    autopilot_option,
    gcs_options,
    parse_gcs,
    parse_sitl,
    sitl_options,
)
from campaign.spec import CampaignSpec, Distribution, Scalar, Value, fail
from flightkit.controllers import controller_names
from launcher.params import param_refusal

STACK_SPEED = 0.0
"""The plant's ``--speed`` in a campaign: unthrottled lockstep."""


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


def draw_rng(seed: int, condition: str, key: str) -> np.random.Generator:
    """The generator of one (seed, condition, key): independent of the controller and of the order."""
    words = np.frombuffer(hashlib.sha256(f"{condition}\0{key}".encode()).digest(), dtype=np.uint32)
    return np.random.default_rng(np.random.SeedSequence([seed, *words.tolist()]))


def _resolve(value: Value, seed: int, condition: str, key: str) -> Scalar | list[Scalar]:
    if isinstance(value, Distribution):
        return value.draw(draw_rng(seed, condition, key))
    if isinstance(value, list):
        return [_resolve(v, seed, condition, f"{key}[{i}]") for i, v in enumerate(value)]  # type: ignore[misc]
    return value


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
    known = controller_names()
    for i, c in enumerate(spec.controllers):
        key = f"controllers[{i}]"
        if c.controller not in known:
            raise fail(key, f"unknown controller {c.controller!r} (known: {', '.join(known)})")
        if c.params_file is not None and not autopilot_option("--params"):
            raise fail(f"{key}.params_file", "this autopilot has no --params option")
        for name, value in c.params:
            if (reason := param_refusal(name, value)) is not None:
                raise fail(f"{key}.params.{name}", reason)
    options = gcs_options(spec.mission_command)
    if options is None:
        raise fail("mission.command", f"gcs has no command {spec.mission_command!r}")
    for name, _ in spec.mission:
        if _flag(name) not in options:
            raise fail(f"mission.{name}", f"gcs {spec.mission_command} has no option {_flag(name)}")
    for ci, condition in enumerate(spec.conditions):
        for name, _ in condition.sitl:
            if _flag(name) not in sitl_options():
                raise fail(f"conditions[{ci}].sitl.{name}", f"sitl has no option {_flag(name)}")
    mission = [spec.mission_command, *_flags(list(spec.mission))]
    try:
        parse_gcs(mission)
    except ArgumentsRefused as exc:
        raise fail(_refused_key("mission", [n for n, _ in spec.mission], str(exc)), str(exc)) from None
    for i, c in enumerate(spec.controllers):
        try:
            parse_gcs([*mission, "--controller", c.controller])
        except ArgumentsRefused as exc:
            raise fail(f"controllers[{i}]", f"gcs {spec.mission_command}: {exc}") from None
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
                    raise fail(key, f"{exc}{_at_seed(condition.sitl, seed)}") from None
                sitl_cache[sitl_args] = tuple(
                    (n, _column_value(v)) for n, v in parsed.items() if n not in ("listen", "seed", "verbose")
                )
            drawn = {n: _resolve(v, seed, condition.name, f"params.{n}") for n, v in condition.params}
            for name, value in drawn.items():
                if (reason := param_refusal(name, value)) is not None:  # type: ignore[arg-type]
                    raise fail(f"{ckey}.params.{name}", f"{reason}{_at_seed(condition.params, seed)}")
            for c in spec.controllers:
                if clash := sorted(set(drawn) & {n for n, _ in c.params}):
                    raise fail(f"{ckey}.params.{clash[0]}", f"also set by controller {c.name!r}")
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
