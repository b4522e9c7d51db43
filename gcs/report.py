"""``gcs report``: compare finished runs of any controllers, and each against the paper's claims.

Each run folder holds the ``summary.json`` and ``telemetry.csv`` that ``gcs fly-square`` wrote; the
runs may be of any number and mix of controllers (:mod:`flightkit.controllers`), one column each. The
report folder gets the overlaid Figures 2–7 and ``report.md`` with the tables. The paper's comparison
claims set every run against the first run of the baseline controller (the PID), when there is one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flightkit.controllers import BASELINE_CONTROLLER, label_of
from gcs.csvlog import read_flight_csv
from gcs.metrics import METRICS
from gcs.plots import FIGURES, Run, write_figures
from gcs.summary import read_summary

RISE_CLAIM_S = 4.0
SETTLE_CLAIM_S = 5.0


class ReportError(ValueError):
    """A run folder that cannot be reported on; the message names it."""


@dataclass(frozen=True)
class RunRecord:
    """One run folder read back."""

    folder: Path
    label: str
    summary: dict[str, Any]
    run: Run

    @property
    def metrics(self) -> dict[str, float | None]:
        """The flight's metrics from its summary."""
        return self.summary.get("metrics", {})


def load_runs(folders: Sequence[Path]) -> list[RunRecord]:
    """Read each folder; labels are the controllers' labels, made unique with the folder name if needed."""
    summaries = []
    for folder in folders:
        for name in ("summary.json", "telemetry.csv"):
            if not (folder / name).is_file():
                raise ReportError(f"{folder}: no {name} (not a fly-square run folder)")
        try:
            summary = read_summary(folder / "summary.json")
        except (OSError, ValueError) as exc:
            raise ReportError(f"{folder / 'summary.json'}: unreadable ({exc!r})") from None
        if "step" in summary:
            raise ReportError(f"{folder}: a fly-step run (gcs report compares fly-square runs; "
                              "campaign report compares steps)")
        try:
            side_m, alt_m = float(summary["square"]["side_m"]), float(summary["square"]["alt_m"])
        except (ValueError, KeyError, TypeError) as exc:
            raise ReportError(f"{folder / 'summary.json'}: unreadable ({exc!r})") from None
        summaries.append((folder, summary, side_m, alt_m))
    controllers = [summary.get("controller") for _, summary, _, _ in summaries]
    names = [
        label_of(c) if c else folder.name.upper()
        for c, (folder, _, _, _) in zip(controllers, summaries, strict=True)
    ]
    records = []
    for (folder, summary, side_m, alt_m), name, controller in zip(summaries, names, controllers, strict=True):
        label = f"{name} ({folder.name})" if names.count(name) > 1 else name
        try:
            log = read_flight_csv(folder / "telemetry.csv")
        except (OSError, ValueError) as exc:
            raise ReportError(f"{folder / 'telemetry.csv'}: unreadable ({exc})") from None
        records.append(RunRecord(folder, label, summary, Run(label, log, side_m, alt_m, controller)))
    return records


def _number(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def baseline_of(records: Sequence[RunRecord]) -> RunRecord | None:
    """The run the comparison claims are measured against: the first of the baseline controller."""
    return next((r for r in records if r.summary.get("controller") == BASELINE_CONTROLLER), None)


def claims(records: Sequence[RunRecord]) -> list[list[str]]:
    """Rows ``claim | per-run value | verdict`` for the paper's claims; the comparisons with the
    baseline only when there is a baseline run and another."""

    def per_run(key: str, limit: float) -> tuple[list[str], str]:
        values = [r.metrics.get(key) for r in records]
        cells = [f"{_number(v)} s {'✓' if v is not None and v <= limit else '✗'}" for v in values]
        held = all(v is not None and v <= limit for v in values)
        return cells, "holds" if held else "does not hold for every run"

    rows = []
    cells, verdict = per_run("takeoff_rise_time_s", RISE_CLAIM_S)
    rows.append([f"altitude reached within {RISE_CLAIM_S:g} s (rise time to 95 %)", *cells, verdict])
    cells, verdict = per_run("takeoff_settling_time_2pct_s", SETTLE_CLAIM_S)
    rows.append([f"stable by {SETTLE_CLAIM_S:g} s (settling into ±2 %)", *cells, verdict])
    baseline = baseline_of(records)
    compared = [r for r in records if r is not baseline]
    if baseline is None or not compared:
        return rows
    for key, what in (("cross_track_straight_rmse_m", "cross-track"), ("alt_legs_rmse_m", "altitude")):
        cells = [f"{_number(r.metrics.get(key), 3)} m" for r in records]
        claim = f"lower steady-state {what} error than {label_of(BASELINE_CONTROLLER)} (RMSE on the legs)"
        verdicts = [_compare(r, baseline, key) for r in compared]
        if len(compared) > 1:
            verdicts = [f"{r.label}: {v}" for r, v in zip(compared, verdicts, strict=True)]
        rows.append([claim, *cells, "; ".join(verdicts)])
    return rows


def _compare(run: RunRecord, baseline: RunRecord, key: str) -> str:
    a, b = run.metrics.get(key), baseline.metrics.get(key)
    if a is None or b is None or b == 0:
        return "no data"
    held = "holds" if a < b else "does not hold"
    return f"{held} ({a / b:.0%} of {label_of(BASELINE_CONTROLLER)})"


def metric_rows(records: Sequence[RunRecord]) -> list[list[str]]:
    """Rows ``label | per-run value`` of every metric in :data:`gcs.metrics.METRICS`, then any other key
    a summary holds (written by another version), named by its key."""
    known = {m.key for m in METRICS}
    others = sorted({key for r in records for key in r.metrics} - known)
    rows = [[m.label, *(_number(r.metrics.get(m.key), m.digits) for r in records)] for m in METRICS]
    return rows + [[f"`{key}`", *(_number(r.metrics.get(key), 3) for r in records)] for key in others]


def markdown(records: Sequence[RunRecord], figures: Sequence[str]) -> str:
    """The text of ``report.md``."""
    labels = [r.label for r in records]
    lines = ["# Square flight report", "", "## Runs", ""]
    run_rows = []
    for r in records:
        s = r.summary
        square = s.get("square", {})
        flown = f"{square.get('side_m')} m at {square.get('alt_m')} m, {square.get('speed_mps')} m/s"
        durations = [_number(s.get("sim_duration_s"), 1), _number(s.get("wall_duration_s"), 1)]
        seed = "–" if s.get("seed") is None else str(s["seed"])
        run_rows.append([r.label, f"`{r.folder}`", s.get("result", "?"), seed, flown, *durations])
    header = ["run", "folder", "result", "seed", "square", "sim time (s)", "wall time (s)"]
    lines += _table(header, run_rows)
    lines += ["", "## Metrics (on truth unless marked)", ""]
    lines += _table(["metric", *labels], metric_rows(records))
    lines += ["", "## The paper's claims", ""]
    lines += _table(["claim", *labels, "verdict"], claims(records))
    if baseline_of(records) is None or len(records) < 2:
        lines += ["", f"(The comparison claims need a {label_of(BASELINE_CONTROLLER)} run and another.)"]
    lines += ["", "## Figures", ""]
    for name in figures:
        caption = (FIGURES[name].__doc__ or name).splitlines()[0].rstrip(".")
        lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    lines += ["Metric definitions: docs/gcs.md.", ""]
    return "\n".join(lines)


def write_report(folders: Sequence[Path], out_dir: Path) -> Path:
    """Overlay plots and ``report.md`` for the run ``folders`` into ``out_dir``; returns report.md."""
    records = load_runs(folders)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"cannot make folder {out_dir}: {exc.strerror}") from None
    write_figures([r.run for r in records], out_dir)
    path = out_dir / "report.md"
    path.write_text(markdown(records, list(FIGURES)))
    return path
