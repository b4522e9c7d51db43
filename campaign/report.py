"""``campaign report DIR``: DIR/report.md and PNG plots from DIR/results.parquet.

report.md: the flights (ok / failed / timeout), a robustness table (straight-leg cross-track RMSE on
the estimate and on truth per condition, with the paired per-seed ratios and their 95 % bootstrap
intervals), per condition every metric per controller (mean ± std) with the paired ratios, the pass
rates of the paper's claims (:mod:`campaign.stats`), and every failed flight with its reason.

Plots, per condition: ``dist_<condition>.png`` (each metric's distribution per controller, box and
points), ``cdf_<condition>.png`` (the straight-leg cross-track RMSE on truth and on the estimate);
``ratios.png``: the paired ratios of those two across the conditions.
"""

from __future__ import annotations

import itertools
import json
import math
import textwrap
from pathlib import Path

import numpy as np

from campaign.results import LEADING, TABLE, read_rows
from campaign.runner import CAMPAIGN_FILE
from campaign.stats import (
    FLIGHT_CLAIMS,
    PAIRED_CLAIMS,
    Ratio,
    Rows,
    Summary,
    flight_pass_rate,
    ok_rows,
    paired_ratio,
    summarize,
    values,
)
from gcs.metrics import METRICS
from gcs.plots import controller_color, new_figure

REPORT = "report.md"
STRAIGHT_RMSE = ("cross_track_straight_rmse_m", "est_cross_track_straight_rmse_m")
"""The robustness table's and the CDFs' metrics: on truth, on the estimate."""
LABELS = {m.key: m.label for m in METRICS}
DIGITS = {m.key: m.digits for m in METRICS}
PANEL_IN = 2.6
TITLE_CHARS = 36


class ReportError(Exception):
    """The report cannot be written; the message says why in one line."""


# ------------------------------------------------------------------------------------- reading
def _order(seen: list[str], preferred: list[str]) -> list[str]:
    return [n for n in preferred if n in seen] + [n for n in seen if n not in preferred]


def load(out_dir: Path) -> tuple[str, Rows, list[str], list[str]]:
    """(campaign name, rows, controllers, conditions) of a campaign folder, in the spec's order."""
    table = out_dir / TABLE
    if not table.is_file():
        raise ReportError(f"{out_dir}: no {TABLE} (run `campaign run SPEC.toml --out {out_dir}` first)")
    try:
        rows = read_rows(table)
    except OSError as exc:
        raise ReportError(f"{table}: {exc}") from None
    try:
        record = json.loads((out_dir / CAMPAIGN_FILE).read_text())
    except (OSError, ValueError):
        record = {}
    controllers = _order(list(dict.fromkeys(r["controller"] for r in rows)), record.get("controllers", []))
    conditions = _order(list(dict.fromkeys(r["condition"] for r in rows)), record.get("conditions", []))
    return record.get("name", out_dir.name), rows, controllers, conditions


def metric_keys(rows: Rows) -> list[str]:
    """Every metric column with a value in some ok row: the METRICS order first, then the others."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    metrics = [c for c in columns if c not in LEADING and not c.startswith(("sitl.", "param."))]
    present = [m for m in metrics if values(ok_rows(rows), m).size]
    return _order(present, [m.key for m in METRICS])


# ------------------------------------------------------------------------------------- formatting
def _digits(metric: str) -> int:
    return DIGITS.get(metric, 3)


def _summary_cell(s: Summary | None, metric: str) -> str:
    if s is None:
        return "–"
    d = _digits(metric)
    cell = f"{s.mean:.{d}f} ± {s.std:.{d}f}"
    return cell if s.n == s.of else f"{cell} ({s.n}/{s.of})"


def _ratio_cell(r: Ratio | None) -> str:
    if r is None:
        return "–"
    ci = f" [{r.ci_low:.2f}, {r.ci_high:.2f}]" if r.ci_low is not None and r.ci_high is not None else ""
    return f"{r.mean:.2f}{ci} (n {r.n})"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]


def _pairs(controllers: list[str]) -> list[tuple[str, str]]:
    return list(itertools.combinations(controllers, 2))


def _select(rows: Rows, condition: str, controller: str) -> Rows:
    return [r for r in rows if r["condition"] == condition and r["controller"] == controller]


def _cells(rows: Rows, condition: str, controllers: list[str], metric: str) -> list[str]:
    """Each controller's summary of ``metric`` in ``condition``, then every pair's ratio."""
    cells = [_summary_cell(summarize(_select(rows, condition, c), metric), metric) for c in controllers]
    return cells + [_ratio_cell(_ratio(rows, condition, a, b, metric)) for a, b in _pairs(controllers)]


def _ratio(rows: Rows, condition: str, a: str, b: str, metric: str) -> Ratio | None:
    return paired_ratio(_select(rows, condition, a), _select(rows, condition, b), metric)


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


# ------------------------------------------------------------------------------------- markdown
def markdown(name: str, rows: Rows, controllers: list[str], conditions: list[str], figures: list[str]) -> str:
    """report.md."""
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "timeout")}
    seeds = sorted({int(r["seed"]) for r in rows})
    lines = [
        f"# Campaign {name}",
        "",
        f"{len(rows)} flights: {status['ok']} ok, {status['failed']} failed, {status['timeout']} timed out; "
        f"controllers {', '.join(controllers)}; conditions {', '.join(conditions)}; "
        f"{len(seeds)} seeds ({seeds[0]}–{seeds[-1]})." if rows else "No flights.",
        "",
        "Statistics are over the ok flights; mean ± sample std over seeds. A ratio A/B is the mean of the "
        "per-seed ratios (the flights of a seed meet the same noise and conditions), with its 95 % "
        "bootstrap confidence interval (`scipy.stats.bootstrap`, BCa) and the number of seeds both flew.",
        "",
    ]
    pairs = _pairs(controllers)
    lines += ["## Robustness: straight-leg cross-track RMSE (m)", ""]
    header = ["condition"]
    for metric in STRAIGHT_RMSE:
        where = "truth" if metric == STRAIGHT_RMSE[0] else "est."
        header += [f"{c} {where}" for c in controllers] + [f"{a}/{b} {where}" for a, b in pairs]
    body = [[c, *(x for m in STRAIGHT_RMSE for x in _cells(rows, c, controllers, m))] for c in conditions]
    lines += [*_table(header, body), ""]
    metrics = metric_keys(rows)
    for condition in conditions:
        lines += [f"## {condition}", ""]
        if settings := _settings_line(rows, condition):
            lines += [settings, ""]
        header = ["metric", *controllers, *(f"{a}/{b}" for a, b in pairs)]
        body = [[LABELS.get(m, m), *_cells(rows, condition, controllers, m)] for m in metrics]
        lines += [*_table(header, body), ""]
    lines += ["## The paper's claims: pass rates", ""]
    header = ["claim", "condition", *controllers]
    body = []
    for claim in FLIGHT_CLAIMS:
        for condition in conditions:
            cells = []
            for c in controllers:
                met, n = flight_pass_rate(_select(rows, condition, c), claim)
                cells.append(f"{met}/{n} ({100.0 * met / n:.0f} %)" if n else "–")
            body.append([claim.text, condition, *cells])
    lines += [*_table(header, body), ""]
    if pairs:
        header = ["claim", "condition", *(f"{a} below {b}" for a, b in pairs)]
        body = []
        for claim in PAIRED_CLAIMS:
            for condition in conditions:
                cells = []
                for a, b in pairs:
                    r = _ratio(rows, condition, a, b, claim.metric)
                    cells.append(f"{r.below_one}/{r.n} seeds, ratio {_ratio_cell(r)}" if r else "–")
                body.append([claim.text, condition, *cells])
        lines += [*_table(header, body), ""]
    failures = [r for r in rows if r["status"] != "ok"]
    lines += ["## Failures", ""]
    if failures:
        body = [[r["condition"], r["controller"], str(r["seed"]), r["status"],
                 str(r["reason"]).replace("|", "/"), f"`{r['run_dir']}`"] for r in failures]
        lines += _table(["condition", "controller", "seed", "status", "reason", "run folder"], body)
    else:
        lines.append(f"None of {len(rows)} flights." if rows else "None.")
    lines += ["", "## Plots", "", *(f"- [{f}]({f})" for f in figures), ""]
    return "\n".join(lines)


def _settings_line(rows: Rows, condition: str) -> str:
    """What sets ``condition`` apart: its sitl values and parameters that are not the same in every
    flight of the table (a fixed value, or the range of a drawn one)."""
    mine = [r for r in rows if r["condition"] == condition]
    keys = list(dict.fromkeys(k for r in rows for k in r if k.startswith(("sitl.", "param."))))
    parts = []
    for key in keys:
        everywhere = {repr(r.get(key)) for r in rows}
        here = [r.get(key) for r in mine]
        if len(everywhere) == 1 or not here:
            continue
        numbers = [v for v in here if isinstance(v, int | float) and not isinstance(v, bool)]
        if len({repr(v) for v in here}) == 1:
            parts.append(f"`{key}` = {here[0]}")
        elif len(numbers) == len(here):
            parts.append(f"`{key}` drawn per seed, {min(numbers):.4g} … {max(numbers):.4g}")
        else:
            parts.append(f"`{key}` drawn per seed, of {', '.join(sorted({str(v) for v in here}))}")
    return ("Settings: " + "; ".join(parts) + ".") if parts else ""


# ------------------------------------------------------------------------------------- figures
def _distribution_figure(
    rows: Rows, condition: str, controllers: list[str], metrics: list[str], path: Path
) -> None:
    cols = 4
    panels = max(1, len(metrics))
    fig = new_figure(figsize=(cols * PANEL_IN, math.ceil(panels / cols) * PANEL_IN))
    axes = fig.subplots(math.ceil(panels / cols), cols, squeeze=False).ravel()
    rng = np.random.default_rng(0)  # the points' horizontal jitter
    for ax, metric in zip(axes, metrics, strict=False):
        data = [values(ok_rows(_select(rows, condition, c)), metric) for c in controllers]
        positions = [i for i, d in enumerate(data) if d.size]
        if positions:
            ax.boxplot([data[i] for i in positions], positions=positions, widths=0.5, showfliers=False)
        for i, d in enumerate(data):
            jitter = rng.uniform(-0.15, 0.15, d.size)
            ax.scatter(i + jitter, d, s=8, color=controller_color(i, controllers[i]), alpha=0.7)
        ax.set_xticks(range(len(controllers)), controllers)
        ax.set_title(textwrap.fill(LABELS.get(metric, metric), TITLE_CHARS), fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    fig.suptitle(f"{condition}: each metric per controller (ok flights)")
    fig.savefig(path, dpi=80)


def _cdf_figure(rows: Rows, condition: str, controllers: list[str], path: Path) -> None:
    fig = new_figure(figsize=(9, 3.5))
    for ax, metric in zip(fig.subplots(1, 2), STRAIGHT_RMSE, strict=True):
        for i, c in enumerate(controllers):
            v = np.sort(values(ok_rows(_select(rows, condition, c)), metric))
            if v.size:
                fraction = np.arange(1, v.size + 1) / v.size
                ax.step(v, fraction, where="post", label=c, color=controller_color(i, c))
        ax.set_xlabel(LABELS.get(metric, metric))
        ax.set_ylabel("fraction of flights")
        ax.grid(alpha=0.3)
        if ax.get_lines():
            ax.legend(fontsize=8)
    fig.suptitle(f"{condition}: CDF of the straight-leg cross-track RMSE")
    fig.savefig(path, dpi=80)


def _ratio_figure(rows: Rows, controllers: list[str], conditions: list[str], path: Path) -> bool:
    pairs = _pairs(controllers)
    if not pairs:
        return False
    fig = new_figure(figsize=(9, 0.5 * len(conditions) * len(pairs) + 1.5))
    for ax, metric in zip(fig.subplots(1, 2, sharey=True), STRAIGHT_RMSE, strict=True):
        labels = []
        for k, (condition, (a, b)) in enumerate(itertools.product(conditions, pairs)):
            r = _ratio(rows, condition, a, b, metric)
            labels.append(f"{condition} {a}/{b}")
            if r is None:
                continue
            err = None
            if r.ci_low is not None and r.ci_high is not None:
                err = [[r.mean - r.ci_low], [r.ci_high - r.mean]]
            ax.errorbar([r.mean], [k], xerr=err, fmt="o", color="black", capsize=3)
        ax.axvline(1.0, color="grey", linestyle="--")
        ax.set_yticks(range(len(labels)), labels, fontsize=8)
        ax.set_xlabel(f"per-seed ratio, {LABELS.get(metric, metric)}", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("paired ratios with 95 % bootstrap intervals")
    fig.savefig(path, dpi=80)
    return True


def write_report(out_dir: Path) -> Path:
    """report.md and the plots in the campaign folder ``out_dir``; the path of report.md."""
    out_dir = Path(out_dir)
    name, rows, controllers, conditions = load(out_dir)
    metrics = metric_keys(rows)
    figures = []
    try:
        for condition in conditions:
            for prefix, draw in (
                ("dist", lambda p, c=condition: _distribution_figure(rows, c, controllers, metrics, p)),
                ("cdf", lambda p, c=condition: _cdf_figure(rows, c, controllers, p)),
            ):
                path = out_dir / f"{prefix}_{_slug(condition)}.png"
                draw(path)
                figures.append(path.name)
        if _ratio_figure(rows, controllers, conditions, out_dir / "ratios.png"):
            figures.append("ratios.png")
        path = out_dir / REPORT
        path.write_text(markdown(name, rows, controllers, conditions, figures))
    except OSError as exc:
        raise ReportError(f"cannot write into {out_dir}: {exc.strerror or exc}") from None
    return path
