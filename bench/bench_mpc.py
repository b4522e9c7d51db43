"""MPC solve times over the problems of a flight, for N = 10, 20, 40 (and the PID as tracking baseline).

Flies the 10 m square at 2 m/s, 5 m altitude (reference stopping at each corner) in closed loop on the
bench flight model (:mod:`bench.flight_model`: 6-DOF body, motors, the real inner loop), with seeded
noise on the position/velocity estimate so every QP differs. Reports median / p95 / p99 / max solve
time (wall clock around OSQP update + solve), iterations, fallbacks, the whole 50 Hz update time, and
the straight-leg cross-track RMSE. Writes ``bench/out/mpc.json``.

    .venv/bin/python -m bench.bench_mpc [--horizons 10 20 40] [--seed 1]

The machine is shared: tails (p99, max) include time the process was not scheduled.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

import numpy as np

from autopilot.control import (
    Fallback,
    MpcConfig,
    MpcPositionController,
    PidPositionController,
    PositionController,
)
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from bench.flight_model import SquareMission, cross_track, fly, takeoff_metrics

OUT_PATH = Path(__file__).with_name("out") / "mpc.json"
NOISE = {"noise_pos_m": 0.02, "noise_vel_mps": 0.03}


class TimedController:
    """Wraps a position controller to time each whole ``update`` call (wall clock, benchmark only)."""

    def __init__(self, inner: PositionController) -> None:
        self.inner = inner
        self.update_times_s: list[float] = []

    def update(self, state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint:
        t0 = time.perf_counter()
        out = self.inner.update(state, ref)
        self.update_times_s.append(time.perf_counter() - t0)
        return out

    def reset(self, state: EstimatedState, last: AttitudeThrustSetpoint | None) -> None:
        self.inner.reset(state, last)


def _ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values) * 1e3
    out = {k: round(float(np.percentile(a, p)), 4) for k, p in (("median", 50), ("p95", 95), ("p99", 99))}
    return out | {"max": round(float(a.max()), 4)}


def _tracking(log, mission: SquareMission) -> dict[str, float]:
    ct = cross_track(log, mission)
    t95, overshoot = takeoff_metrics(log, mission)
    return {
        "cross_track_rmse_m": round(float(np.sqrt(np.mean(ct**2))), 5),
        "cross_track_max_m": round(float(ct.max()), 5),
        "takeoff_t95_s": round(t95, 3),
        "takeoff_overshoot_pct": round(overshoot, 2),
    }


def run(horizons: list[int], seed: int) -> dict:
    mission = SquareMission()
    results: dict = {"machine": platform.processor() or platform.machine(), "seed": seed, "noise": NOISE}
    pid = TimedController(PidPositionController())
    log = fly(pid, mission, seed=seed, **NOISE)
    results["pid"] = {"update_ms": _ms(pid.update_times_s), **_tracking(log, mission)}
    results["mpc"] = {}
    for n in horizons:
        mpc = MpcPositionController(dataclasses.replace(MpcConfig(), horizon=n))
        flown = Fallback(mpc, PidPositionController())  # as the autopilot's registry builds it
        timed = TimedController(flown)
        log = fly(timed, mission, rows=n + 1, seed=seed, **NOISE)
        iters = np.asarray(mpc.iterations)
        results["mpc"][str(n)] = {
            "solves": len(mpc.solve_times_s),
            "solve_ms": _ms(list(mpc.solve_times_s)),
            "update_ms": _ms(timed.update_times_s),
            "iterations": {
                "median": float(np.median(iters)),
                "p95": float(np.percentile(iters, 95)),
                "p99": float(np.percentile(iters, 99)),
                "max": int(iters.max()),
            },
            "solve_failures": mpc.solve_failures,
            "fallbacks": flown.fallbacks,
            **_tracking(log, mission),
        }
    return results


def print_table(results: dict) -> None:
    cols = [
        "N",
        "solves",
        "med ms",
        "p95 ms",
        "p99 ms",
        "max ms",
        "it med",
        "it p99",
        "it max",
        "fail",
        "upd p99",
        "ct rmse",
        "ct max",
    ]
    print(" ".join(f"{c:>7}" for c in cols))
    for n, r in results["mpc"].items():
        s, it = r["solve_ms"], r["iterations"]
        row = [
            n,
            r["solves"],
            s["median"],
            s["p95"],
            s["p99"],
            s["max"],
            it["median"],
            it["p99"],
            it["max"],
            r["solve_failures"],
            r["update_ms"]["p99"],
            r["cross_track_rmse_m"],
            r["cross_track_max_m"],
        ]
        print(" ".join(f"{v:>7.4g}" if isinstance(v, float) else f"{v:>7}" for v in row))
    p = results["pid"]
    print(
        f"PID: update p99 {p['update_ms']['p99']:.3f} ms, cross-track rmse {p['cross_track_rmse_m']:.4f} m, "
        f"max {p['cross_track_max_m']:.4f} m"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    results = run(args.horizons, args.seed)
    print_table(results)
    OUT_PATH.parent.mkdir(parents=True, exist_ok=True)
    OUT_PATH.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {OUT_PATH}")


if __name__ == "__main__":
    main()
