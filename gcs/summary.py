"""``summary.json``: the outcome, the configuration, the metrics and the software versions of one flight."""

from __future__ import annotations

import importlib.metadata
import json
import platform
import tomllib
from pathlib import Path
from typing import Any

PROJECT = "quad-mpc-sitl"
PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"


def versions(autopilot_sw_version: int | None = None) -> dict[str, str]:
    """Versions of this project, Python and the libraries the logs and plots depend on."""
    out = {"project": _project_version(), "python": platform.python_version()}
    for package in ("pymavlink", "numpy", "matplotlib"):
        out[package] = importlib.metadata.version(package)
    if autopilot_sw_version is not None:
        out["autopilot_flight_sw"] = f"0x{autopilot_sw_version:08x}"
    return out


def _project_version() -> str:
    """The installed distribution's version, else the source tree's pyproject.toml version."""
    try:
        return importlib.metadata.version(PROJECT)
    except importlib.metadata.PackageNotFoundError:
        with open(PYPROJECT, "rb") as f:
            return str(tomllib.load(f)["project"]["version"])


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """Write ``summary`` as indented JSON (NaN is not valid JSON: absent values are null)."""
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")


def read_summary(path: Path) -> dict[str, Any]:
    """Read a ``summary.json``."""
    return json.loads(path.read_text())
