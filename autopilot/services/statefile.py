"""The autopilot's state on disk (parameters, mission): JSON written so a crash never leaves half a file."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

logger = logging.getLogger(__name__)


def save_json(path: Path, data: object, what: str, sort_keys: bool = False) -> str | None:
    """Write ``data`` to ``path`` atomically (temp file, fsync, rename); None when saved, else the
    STATUSTEXT that says ``what`` was not (the error is also logged). Never raises."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "w") as f:
            json.dump(data, f, indent=1, sort_keys=sort_keys)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        logger.error("cannot save %s to %s: %s", what, path, exc)
        return f"{what} not saved ({exc.strerror or exc}): lost at restart"
    return None
