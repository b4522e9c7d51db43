"""Tracking benchmark: the controllers against the PID on the full stack, over seeds, nominal and with
model error and wind.

Every flight is the real thing: ``sitl``, ``autopilot`` and ``gcs fly-square`` on loopback UDP through
:class:`launcher.stack.Stack` (as ``flystack fly`` starts them), lockstep and unthrottled, one after
the other. The figures are the ``metrics`` of each flight's ``summary.json`` (``gcs/metrics.py``; on
truth unless named ``est_``). Conditions (``sitl`` flags):

========== ===========================
nominal    (none)
mass+20    ``--mass-scale 1.2``
mass-20    ``--mass-scale 0.8``
inertia+20 ``--inertia-scale 1.2``
inertia-20 ``--inertia-scale 0.8``
wind3      ``--wind 3,0,0`` (3 m/s from the south, with the plant's default gusts)
no-noise   ``--no-noise`` (perfect sensors, no gusts: only with ``--conditions``, a diagnostic)
========== ===========================

Prints one table per condition (mean ± std over the seeds, each controller's ratio of the means to the
PID's), the robustness summary and issue #7's verdicts (each controller against the PID), and writes
``bench/out/tracking.json``. The controllers are those of :mod:`flightkit.controllers` (default: MPC
and PID). The run folders
stay in ``bench/out/tracking_runs/<condition>/<controller>-seed<N>/``. ``--param NAME=VALUE`` flies
with autopilot parameters other than the defaults (written to the run's ``--state-dir`` before the
autopilot starts, as a parameter set over MAVLink would persist them), e.g. another MPC tuning.

    python -m bench.bench_tracking [--seeds 5] [--conditions nominal,mass+20,...] [--controllers mpc,pid,...]
                                   [--param LMPC_Q_POS_XY=40 ...] [--runs-dir DIR] [--out FILE]
                                   [--timeout 180] [--reuse]
"""

from __future__ import annotations

import argparse
import asyncio
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.app import CONFIG_CLASSES as AUTOPILOT_CONFIGS
from autopilot.paramspec import specs_of
from autopilot.services.params import ParamStore
from flightkit.controllers import BASELINE_CONTROLLER, COMPARISON, controller_names, label_of
from gcs.metrics import METRICS
from launcher.process import ComponentError
from launcher.stack import Stack

OUT_DIR = Path(__file__).resolve().parent / "out"
OUT_PATH = OUT_DIR / "tracking.json"
RUNS_DIR = OUT_DIR / "tracking_runs"

CONDITIONS: dict[str, list[str]] = {
    "nominal": [],
    "mass+20": ["--mass-scale", "1.2"],
    "mass-20": ["--mass-scale", "0.8"],
    "inertia+20": ["--inertia-scale", "1.2"],
    "inertia-20": ["--inertia-scale", "0.8"],
    "wind3": ["--wind", "3,0,0"],
    "no-noise": ["--no-noise"],
}
DEFAULT_CONDITIONS = ("nominal", "mass+20", "mass-20", "inertia+20", "inertia-20", "wind3")
BASELINE = BASELINE_CONTROLLER
"""What every other controller's ratios and verdicts are measured against."""

TABLE_KEYS = (
    "takeoff_rise_time_s", "takeoff_overshoot_pct", "takeoff_settling_time_2pct_s",
    "takeoff_settling_time_5pct_s", "cross_track_straight_rmse_m", "cross_track_straight_max_m",
    "est_cross_track_straight_rmse_m", "est_cross_track_straight_max_m", "alt_legs_rmse_m",
    "ekf_pos_rmse_m", "ekf_att_rmse_deg",
)
"""The table's rows: the brief's figures, all as summary.json gives them (labels: gcs.metrics.METRICS)."""

DIAGNOSTIC_KEYS = (
    "est_ref_lateral_straight_rmse_m", "est_alt_legs_rmse_m", "est_takeoff_rise_time_s",
    "est_takeoff_overshoot_pct", "est_takeoff_settling_time_2pct_s", "ekf_pos_horizontal_rmse_m",
    "ekf_pos_vertical_rmse_m", "tilt_rate_straight_rms_dps",
)
"""Rows that explain the table: what the controller saw, what the EKF added, what tracking cost."""

LABELS = {m.key: m.label for m in METRICS}

NOMINAL_GAIN = 0.30
"""Issue #7: in nominal conditions a controller's estimated straight-leg cross-track RMSE is at least
this much below the PID's (the claim made for the MPC); under model error and wind it is not above."""
REQUIREMENT_KEY = "est_cross_track_straight_rmse_m"
RISE_CLAIM_S, SETTLE_CLAIM_S = 4.0, 5.0


# ------------------------------------------------------------------------------------------ flying
async def fly(
    run_dir: Path,
    controller: str,
    seed: int,
    sitl_args: list[str],
    timeout_s: float,
    params: dict[str, float],
) -> int:
    """One square flight on the full stack; the ground station's exit code (1 if a process died).

    ``params`` are stored in the autopilot's state folder (``autopilot-state/params.json``, which the
    launcher passes as ``--state-dir``) so the autopilot starts with them.
    """
    state = run_dir / "autopilot-state" / "params.json"
    state.parent.mkdir(parents=True, exist_ok=True)
    state.write_text(json.dumps(params, indent=1, sort_keys=True) + "\n")
    args = ["fly-square", "--controller", controller, "--seed", str(seed), "--out", str(run_dir)]
    try:
        async with Stack(run_dir, controller=controller, seed=seed, sitl_args=sitl_args) as stack:
            return await stack.run_gcs([*args, "--timeout", str(timeout_s)])
    except ComponentError as exc:
        print(f"    {exc}", flush=True)
        return 1


def read_run(run_dir: Path) -> dict[str, Any] | None:
    """The summary of a finished run folder, None if there is none."""
    path = run_dir / "summary.json"
    return json.loads(path.read_text()) if path.is_file() else None


async def fly_all(opts: argparse.Namespace) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Every flight of the benchmark, sequentially: {condition: {controller: [run record, ...]}}."""
    runs: dict[str, dict[str, list[dict[str, Any]]]] = {}
    total = len(opts.conditions) * len(opts.seeds) * len(opts.controllers)
    done = 0
    for condition in opts.conditions:
        runs[condition] = {c: [] for c in opts.controllers}
        for seed in opts.seeds:
            for controller in opts.controllers:
                done += 1
                run_dir = opts.runs_dir / condition / f"{controller}-seed{seed}"
                summary = read_run(run_dir) if opts.reuse else None
                t0 = time.monotonic()
                if summary is None or summary.get("exit_status") != 0:
                    code = await fly(
                        run_dir, controller, seed, CONDITIONS[condition], opts.timeout, opts.params
                    )
                    summary = read_run(run_dir)
                else:
                    code = 0
                wall_s = time.monotonic() - t0
                record = {
                    "seed": seed,
                    "exit_code": code,
                    "run_dir": str(run_dir),
                    "wall_s": round(wall_s, 2),
                    "result": summary.get("result") if summary else None,
                    "flight_wall_s": summary.get("wall_duration_s") if summary else None,
                    "sim_s": summary.get("sim_duration_s") if summary else None,
                    "start_late_s": _late_s(summary),
                    "metrics": summary.get("metrics", {}) if summary else {},
                }
                runs[condition][controller].append(record)
                xte = record["metrics"].get(REQUIREMENT_KEY)
                print(
                    f"[{done}/{total}] {condition:<10} {controller} seed {seed}: exit {code}, "
                    f"{wall_s:.1f} s wall, est. cross-track {_fmt(xte, 4)} m",
                    flush=True,
                )
    return runs


def _late_s(summary: dict[str, Any] | None) -> float | None:
    """How much later than ``--start-at`` the vehicle acknowledged the mission start (s of vehicle time;
    None if unknown or without a fixed start). Up to 0 the vehicle climbed at ``--start-at`` exactly."""
    if not summary or summary.get("start_acked_vehicle_time_s") is None or not summary.get("start_at_s"):
        return None
    return round(summary["start_acked_vehicle_time_s"] - summary["start_at_s"], 3)


# ------------------------------------------------------------------------------------------ statistics
def stats(records: list[dict[str, Any]], key: str) -> dict[str, float | int | None]:
    """Mean, sample std, min, max over the successful flights that have the metric; n of them."""
    ok = [r for r in records if r["exit_code"] == 0]
    values = np.array([r["metrics"][key] for r in ok if r["metrics"].get(key) is not None], dtype=float)
    if values.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0, "of": len(ok)}
    std = float(values.std(ddof=1)) if values.size > 1 else 0.0
    return {
        "mean": float(values.mean()),
        "std": std,
        "min": float(values.min()),
        "max": float(values.max()),
        "n": int(values.size),
        "of": len(ok),
    }


def condition_stats(runs: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, dict[str, Any]]]:
    """{controller: {metric: stats}} for every table and diagnostic row."""
    keys = [*TABLE_KEYS, *DIAGNOSTIC_KEYS]
    return {c: {k: stats(records, k) for k in keys} for c, records in runs.items()}


def paired_ratio(
    runs: dict[str, list[dict[str, Any]]], key: str, controller: str
) -> dict[str, float | int | None]:
    """``controller``/PID of ``key`` seed by seed (the flights of one seed are paired: same noise, same
    start time), mean ± standard error over the seeds both flew."""
    by_seed = {c: {r["seed"]: r["metrics"].get(key) for r in runs.get(c, []) if r["exit_code"] == 0}
               for c in (controller, BASELINE)}
    ratios = np.array([m / by_seed[BASELINE][s] for s, m in by_seed[controller].items()
                       if m is not None and by_seed[BASELINE].get(s)], dtype=float)
    if ratios.size == 0:
        return {"mean": None, "se": None, "n": 0}
    se = float(ratios.std(ddof=1) / math.sqrt(ratios.size)) if ratios.size > 1 else 0.0
    return {"mean": float(ratios.mean()), "se": se, "n": int(ratios.size)}


def verdicts(
    all_stats: dict[str, dict[str, dict[str, dict[str, Any]]]],
    runs: dict[str, dict[str, list[dict[str, Any]]]],
) -> list[dict[str, Any]]:
    """Issue #7's requirement per condition and controller against the PID (on the means over seeds),
    with the paired ratio."""
    out = []
    for condition, by_ctrl in all_stats.items():
        if BASELINE not in by_ctrl:
            continue
        baseline = by_ctrl[BASELINE][REQUIREMENT_KEY]["mean"]
        for controller in compared(by_ctrl):
            value = by_ctrl[controller][REQUIREMENT_KEY]["mean"]
            if value is None or baseline is None:
                continue
            limit = (1.0 - NOMINAL_GAIN) * baseline if condition == "nominal" else baseline
            out.append(
                {
                    "condition": condition,
                    "controller": controller,
                    "claim": "issue #7: est. straight-leg cross-track RMSE "
                    + ("≥ 30 % below PID" if condition == "nominal" else "not above PID"),
                    "value": value,
                    "baseline": baseline,
                    "reduction_pct": 100.0 * (1.0 - value / baseline),
                    "paired_ratio": paired_ratio(runs[condition], REQUIREMENT_KEY, controller),
                    "holds": value <= limit,
                }
            )
    return out


def compared(by_ctrl: dict[str, Any]) -> list[str]:
    """The controllers set against the PID: every one flown but the PID, if the PID flew."""
    return [c for c in by_ctrl if c != BASELINE] if BASELINE in by_ctrl else []


def paper_claims(runs: dict[str, dict[str, list[dict[str, Any]]]]) -> list[dict[str, Any]]:
    """Altitude within 4 s and stable (±2 %) by 5 s, per controller, counted over every nominal flight."""
    out = []
    for controller, records in runs.get("nominal", {}).items():
        ok = [r["metrics"] for r in records if r["exit_code"] == 0]
        rise = [m.get("takeoff_rise_time_s") for m in ok]
        settle = [m.get("takeoff_settling_time_2pct_s") for m in ok]
        out.append(
            {
                "controller": controller,
                "flights": len(ok),
                "rise_within_4s": sum(1 for v in rise if v is not None and v <= RISE_CLAIM_S),
                "settled_2pct_by_5s": sum(1 for v in settle if v is not None and v <= SETTLE_CLAIM_S),
            }
        )
    return out


# ------------------------------------------------------------------------------------------ printing
def _fmt(value: float | None, digits: int = 3) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _cell(s: dict[str, Any], digits: int) -> str:
    if s["mean"] is None:
        return "–"
    cell = f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f}"
    return cell if s["n"] == s["of"] else f"{cell} ({s['n']}/{s['of']})"


def _digits(key: str) -> int:
    return 3 if key.endswith("_m") else 2


def print_condition(name: str, by_ctrl: dict[str, dict[str, dict[str, Any]]]) -> None:
    """One condition's table: every metric, mean ± std per controller, and each one's ratio to the PID."""
    ctrls = list(by_ctrl)
    others = compared(by_ctrl)
    header = ["metric", *(label_of(c) for c in ctrls), *(f"{label_of(c)}/PID" for c in others)]
    rows = []
    for key in (*TABLE_KEYS, "", *DIAGNOSTIC_KEYS):
        if not key:
            rows.append(["(diagnostics)"] + [""] * (len(header) - 1))
            continue
        row = [LABELS[key], *(_cell(by_ctrl[c][key], _digits(key)) for c in ctrls)]
        b = by_ctrl[BASELINE][key]["mean"] if others else None
        for c in others:
            a = by_ctrl[c][key]["mean"]
            row.append(_fmt(a / b, 2) if a is not None and b else "–")
        rows.append(row)
    print(f"\n== {name} ({' '.join(CONDITIONS[name]) or 'no sitl flags'})")
    print_table(header, rows)


def print_table(header: list[str], rows: list[list[str]]) -> None:
    """Aligned columns: the first left, the others right."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        cells = [c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))]
        print("  " + "  ".join(cells))


def print_summary(result: dict[str, Any]) -> None:
    """The robustness table and the verdicts."""
    print("\n== robustness: straight-leg cross-track RMSE (m), mean ± std over seeds")
    header = ["condition", "controller", "est.", "PID est.", "/PID", "truth", "PID truth"]
    rows = []
    truth = "cross_track_straight_rmse_m"
    for name, by_ctrl in result["stats"].items():
        for controller in compared(by_ctrl):
            own, pid = by_ctrl[controller], by_ctrl[BASELINE]
            e_c, e_p = own[REQUIREMENT_KEY], pid[REQUIREMENT_KEY]
            ratio = _fmt(e_c["mean"] / e_p["mean"], 2) if e_c["mean"] and e_p["mean"] else "–"
            rows.append([
                name, label_of(controller), _cell(e_c, 4), _cell(e_p, 4), ratio, _cell(own[truth], 4),
                _cell(pid[truth], 4),
            ])
    print_table(header, rows)
    late = [
        f"{name} {controller} seed {r['seed']} (+{r['start_late_s']:.2f} s)"
        for name, by_ctrl in result["runs"].items()
        for controller, records in by_ctrl.items()
        for r in records
        if r.get("start_late_s") is not None and r["start_late_s"] > 0.0
    ]
    print("\n== starts acknowledged after --start-at (such a flight may not be its seed's): "
          + (", ".join(late) if late else "none"))
    print("\n== verdicts")
    for v in result["verdicts"]:
        state = "holds" if v["holds"] else "FAILS"
        pr, label = v["paired_ratio"], label_of(v["controller"])
        paired = "" if pr["mean"] is None else f"; seed by seed {label}/PID {pr['mean']:.2f} ± {pr['se']:.2f}"
        print(
            f"  {v['condition']:<11} {v['claim']}: {label} {v['value']:.4f} m, PID {v['baseline']:.4f} m "
            f"({v['reduction_pct']:+.0f} % lower{paired}): {state}"
        )
    for c in result["paper_claims"]:
        n, label = c["flights"], label_of(c["controller"])
        print(
            f"  paper, {label}: altitude within 4 s in {c['rise_within_4s']}/{n} flights, "
            f"settled (±2 %) by 5 s in {c['settled_2pct_by_5s']}/{n}"
        )


# ------------------------------------------------------------------------------------------ main
def source_version() -> dict[str, Any]:
    """The commit the benchmark ran on and the files that differed from it (read-only git calls)."""

    def git(*args: str) -> str:
        try:
            done = subprocess.run(
                ["git", *args],
                cwd=Path(__file__).resolve().parent,
                capture_output=True,
                text=True,
                timeout=10,
            )
        except (OSError, subprocess.TimeoutExpired):
            return ""
        return done.stdout.strip() if done.returncode == 0 else ""

    return {
        "commit": git("rev-parse", "HEAD") or None,
        "modified_files": git("diff", "--name-only", "HEAD").split(),
    }


def machine() -> dict[str, Any]:
    """Where and when the benchmark ran."""
    return {
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(prog="python -m bench.bench_tracking", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0 … N-1), default 5")
    p.add_argument("--first-seed", type=int, default=0, help="first seed")
    p.add_argument(
        "--conditions",
        default=",".join(DEFAULT_CONDITIONS),
        help="comma-separated, of: " + ", ".join(CONDITIONS) + f" (default {','.join(DEFAULT_CONDITIONS)})",
    )
    p.add_argument(
        "--controllers", default=",".join(COMPARISON),
        help=f"comma-separated, of: {', '.join(controller_names())} (default {','.join(COMPARISON)})",
    )
    p.add_argument("--timeout", type=float, default=180.0, help="wall-clock limit of one flight (s)")
    p.add_argument("--runs-dir", type=Path, default=RUNS_DIR, help="where the run folders go")
    p.add_argument("--out", type=Path, default=OUT_PATH, help="the JSON written")
    p.add_argument("--reuse", action="store_true", help="keep runs that already succeeded in --runs-dir")
    p.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="autopilot parameter (repeatable)"
    )
    opts = p.parse_args(argv)
    opts.conditions = [c.strip() for c in opts.conditions.split(",") if c.strip()]
    opts.controllers = [c.strip() for c in opts.controllers.split(",") if c.strip()]
    bad = [c for c in opts.conditions if c not in CONDITIONS] + [
        c for c in opts.controllers if c not in controller_names()
    ]
    if bad or opts.seeds < 1:
        p.error(f"unknown condition or controller {bad}" if bad else "--seeds must be >= 1")
    opts.seeds = list(range(opts.first_seed, opts.first_seed + opts.seeds))
    opts.params = {}
    store = ParamStore(spec for cls in AUTOPILOT_CONFIGS for spec in specs_of(cls))
    for item in opts.param:
        name, _, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            p.error(f"--param {item!r}: expected NAME=VALUE with a number")
        if (reason := store.refusal(name.strip(), number)) is not None:
            p.error(f"--param {item!r}: {reason}")
        opts.params[name.strip()] = number
    return opts


def main(argv: list[str] | None = None) -> None:
    """Fly, aggregate, print, write the JSON."""
    opts = parse_args(argv)
    t0 = time.monotonic()
    runs = asyncio.run(fly_all(opts))
    all_stats = {name: condition_stats(by_ctrl) for name, by_ctrl in runs.items()}
    result = {
        "machine": machine(),
        "source": source_version(),
        "command": " ".join(
            ["python -m bench.bench_tracking", *(argv if argv is not None else sys.argv[1:])]
        ),
        "seeds": opts.seeds,
        "params": opts.params,
        "conditions": {name: CONDITIONS[name] for name in runs},
        "wall_s": round(time.monotonic() - t0, 1),
        "stats": all_stats,
        "verdicts": verdicts(all_stats, runs),
        "paper_claims": paper_claims(runs),
        "runs": runs,
    }
    for name, by_ctrl in all_stats.items():
        print_condition(name, by_ctrl)
    print_summary(result)
    opts.out.parent.mkdir(parents=True, exist_ok=True)
    opts.out.write_text(json.dumps(result, indent=2) + "\n")
    failed = sum(
        1 for by_ctrl in runs.values() for recs in by_ctrl.values() for r in recs if r["exit_code"] != 0
    )
    print(
        f"\n{sum(len(r) for b in runs.values() for r in b.values())} flights ({failed} failed) in "
        f"{result['wall_s']:.0f} s; wrote {opts.out}"
    )


if __name__ == "__main__":
    main()
