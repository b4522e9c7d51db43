"""``DIR/results.parquet``: one row per flight, written as flights finish (pyarrow).

Each finished flight's row is first written as a small parquet file of its own in
``DIR/results.parts/`` (written beside and renamed into place, so never half a file), then
``DIR/results.parquet``, every part as one table, is rewritten the same way. A crash or Ctrl-C
loses no row already written, and a reader never meets half a file. The parts are the record:
results.parquet is rebuilt from them whenever a campaign starts. A row is keyed by (condition,
controller, seed); a flight flown again with other settings replaces its row.

Columns: :data:`LEADING`, then ``sitl.<option>`` for every value the plant ran with (defaults
included), ``param.<NAME>`` for every parameter the campaign set, then every metric of the flight's
summary.json under its own name.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from campaign.flights import Flight

TABLE = "results.parquet"
PARTS = "results.parts"
LEADING = (
    "condition", "controller", "controller_type", "seed", "status", "reason", "wall_s", "sim_s", "worker",
    "settings_hash", "run_dir", "params_file", "start_at_s", "start_acked_vehicle_time_s", "realtime_factor",
)
STATUSES = ("ok", "failed", "timeout")
Key = tuple[str, str, int]


def flight_row(
    flight: Flight,
    status: str,
    reason: str,
    wall_s: float | None,
    worker: str,
    summary: dict[str, Any] | None,
    run_dir: str,
) -> dict[str, Any]:
    """The results row of one flight (``summary``: its summary.json, None if it wrote none; ``wall_s``
    None if the flight never ran to an end on a worker)."""
    summary = summary or {}
    row: dict[str, Any] = {
        "condition": flight.condition, "controller": flight.controller,
        "controller_type": flight.controller_type, "seed": flight.seed, "status": status, "reason": reason,
        "wall_s": round(wall_s, 3) if wall_s is not None else None,
        "sim_s": summary.get("sim_duration_s"), "worker": worker, "settings_hash": flight.settings_hash,
        "run_dir": run_dir, "params_file": flight.params_file, "start_at_s": summary.get("start_at_s"),
        "start_acked_vehicle_time_s": summary.get("start_acked_vehicle_time_s"),
        "realtime_factor": summary.get("realtime_factor"),
    }
    row.update({f"sitl.{name}": value for name, value in flight.sitl_values})
    row.update({f"param.{name}": value for name, value in flight.params})
    row.update(summary.get("metrics") or {})
    return row


def row_key(row: dict[str, Any]) -> Key:
    """(condition, controller, seed) of a row."""
    return row["condition"], row["controller"], int(row["seed"])


def to_table(rows: Iterable[dict[str, Any]]) -> pa.Table:
    """Rows as one table: every column any row has (missing values null), :data:`LEADING` first."""
    rows = list(rows)
    names = list(LEADING)
    for row in rows:
        names += [n for n in row if n not in names]
    return pa.table({name: pa.array([row.get(name) for row in rows]) for name in names})


def _write_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a parquet file, as dicts."""
    return pq.read_table(path).to_pylist()


class Results:
    """The rows of one campaign folder: loaded from its parts, added one by one as flights finish."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir)
        self.parts_dir = self.out_dir / PARTS
        self.rows: dict[Key, dict[str, Any]] = {}
        for part in sorted(self.parts_dir.glob("*.parquet")) if self.parts_dir.is_dir() else ():
            for row in read_rows(part):
                self.rows[row_key(row)] = row

    def _part(self, key: Key) -> Path:
        name = hashlib.sha256(json.dumps(list(key)).encode()).hexdigest()[:20]
        return self.parts_dir / f"{name}.parquet"

    def is_done(self, flight: Flight, retry_failed: bool) -> bool:
        """True if ``flight`` has a row with its settings (an ``ok`` one, with ``retry_failed``)."""
        row = self.rows.get(flight.key)
        if row is None or row["settings_hash"] != flight.settings_hash:
            return False
        return row["status"] == "ok" or not retry_failed

    def add(self, row: dict[str, Any]) -> None:
        """Keep ``row`` (replacing the row of its key): its part first, then the whole table."""
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        key = row_key(row)
        _write_atomic(to_table([row]), self._part(key))
        self.rows[key] = row
        self.write_table()

    def write_table(self) -> None:
        """Rewrite results.parquet from the rows kept (atomically)."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        _write_atomic(to_table(self.rows.values()), self.out_dir / TABLE)
