"""Parameters as data: every tunable of the autopilot is a field of a config dataclass whose metadata
names its MAVLink parameter, range, unit and description.

    @dataclass
    class PositionPidGains:
        xy_p: float = param("MPC_XY_P", 1.5, 0.0, 5.0, "1/s", "Horizontal position P gain")

The parameter server collects :func:`specs_of` every registered config class; the app rebuilds a
config from current values with :func:`config_from_values`. Nothing lists a parameter twice.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

ParamType = Literal["INT32", "REAL32"]
_META_KEY = "param_spec"

T = TypeVar("T")


@dataclass(frozen=True)
class ParamSpec:
    """One MAVLink parameter: name (<= 16 chars), type, default, inclusive range, unit, description."""

    name: str
    default: float
    min_value: float
    max_value: float
    unit: str
    description: str
    param_type: ParamType = "REAL32"

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= 16:
            raise ValueError(f"parameter name {self.name!r} must be 1-16 characters")
        if not self.min_value <= self.default <= self.max_value:
            raise ValueError(
                f"{self.name}: default {self.default} outside [{self.min_value}, {self.max_value}]"
            )

    def accepts(self, value: float) -> bool:
        """True if ``value`` is finite, in range and (for INT32) whole."""
        if value != value or not self.min_value <= value <= self.max_value:
            return False
        return self.param_type == "REAL32" or float(value).is_integer()


def param(
    name: str,
    default: float,
    min_value: float,
    max_value: float,
    unit: str,
    description: str,
    *,
    is_int: bool = False,
) -> Any:
    """A dataclass field backed by a MAVLink parameter (use as the field's default)."""
    spec = ParamSpec(name, default, min_value, max_value, unit, description, "INT32" if is_int else "REAL32")
    value: float = int(default) if is_int else float(default)
    return dataclasses.field(default=value, metadata={_META_KEY: spec})


def specs_of(config_cls: type) -> list[ParamSpec]:
    """The parameter specs of a config dataclass, in field order."""
    return [f.metadata[_META_KEY] for f in dataclasses.fields(config_cls) if _META_KEY in f.metadata]


def config_from_values(config_cls: type[T], values: Mapping[str, float]) -> T:
    """Build ``config_cls`` taking each parameter-backed field from ``values`` (by parameter name)."""
    kwargs = {}
    for f in dataclasses.fields(config_cls):  # type: ignore[arg-type]
        spec: ParamSpec | None = f.metadata.get(_META_KEY)
        if spec is not None and spec.name in values:
            v = values[spec.name]
            kwargs[f.name] = int(v) if spec.param_type == "INT32" else float(v)
    return config_cls(**kwargs)
