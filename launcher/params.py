"""Autopilot parameters a run starts with: stored in its state folder before the autopilot starts,
by the autopilot's own parameter store, as a PARAM_SET over MAVLink would have persisted them."""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from pathlib import Path

from autopilot.app import CONFIG_CLASSES
from autopilot.paramspec import ParamSpec, specs_of
from autopilot.services.params import ParamStore


@cache
def _specs() -> tuple[ParamSpec, ...]:
    return tuple(spec for cls in CONFIG_CLASSES for spec in specs_of(cls))


def param_spec(name: str) -> ParamSpec | None:
    """The autopilot's spec of parameter ``name`` (range, type, unit), or None if it has none."""
    return next((spec for spec in _specs() if spec.name == name), None)


def param_refusal(name: str, value: float) -> str | None:
    """Why the autopilot would refuse ``name = value`` (unknown name, out of range, not an integer),
    or None if it takes it."""
    return ParamStore(_specs()).refusal(name, value)


def store_params(state_dir: Path, params: Mapping[str, float]) -> None:
    """Persist ``params`` in ``state_dir`` for the autopilot to load at start; ValueError naming the
    first refused value, OSError if the folder cannot be written."""
    store = ParamStore(_specs(), state_dir)
    for name, value in params.items():
        if (reason := store.refusal(name, value)) is not None:
            raise ValueError(reason)
        store.set(name, value)
    if store.save_error is not None:
        raise OSError(store.save_error)
