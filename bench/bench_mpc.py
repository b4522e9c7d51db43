"""MPC solve times over the problems of a flight, for N = 10, 20, 40 (and the PID as tracking baseline).

Flies the 10 m square at 2 m/s, 5 m altitude (reference stopping at each corner) in closed loop on the
bench flight model (:mod:`bench.flight_model`: 6-DOF body, motors, the real inner loop), with seeded
noise on the position/velocity estimate so every QP differs. Reports median / p95 / p99 / max solve
time (wall clock around OSQP update + solve), iterations, fallbacks, the whole 50 Hz update time, and
the straight-leg cross-track RMSE. Writes ``bench/out/mpc.json``.

The attitude MPC (``--controller mpc-att``'s inner loop, :mod:`bench.mpc_att_flight`) has its own
table and ``bench/out/mpc_att.json``: solve times at 250 Hz and its horizon over the square and an
aggressive square, flown on the SITL plant model, without and with the vertical reference ("+z");
``--mpc-att`` runs only that part.

    .venv/bin/python -m bench.bench_mpc [--horizons 10 20 40] [--seed 1] [--mpc-att]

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

from autopilot.control import MpcConfig, MpcPositionController, PidPositionController
from autopilot.control.mpc_attitude import AttitudeMpcConfig
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon
from bench.flight_model import SquareMission, cross_track, fly, takeoff_metrics
from bench.mpc_att_flight import AGGRESSIVE, NOMINAL, fly_square, kinds_share

OUT_PATH = Path(__file__).with_name("out") / "mpc.json"
ATT_OUT_PATH = Path(__file__).with_name("out") / "mpc_att.json"
ATT_REPEATS = 3
ATT_FLIGHTS = (  # name, square, whether the MPC gets the reference horizon (its vertical reference)
    ("nominal", NOMINAL, False),
    ("aggressive", AGGRESSIVE, False),
    ("nominal+z", NOMINAL, True),
    ("aggr.+z", AGGRESSIVE, True),
)
NOISE = {"noise_pos_m": 0.02, "noise_vel_mps": 0.03}


class TimedController:
    """Wraps a position controller to time each whole ``update`` call (wall clock, benchmark only)."""

    def __init__(self, inner: MpcPositionController | PidPositionController) -> None:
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
        timed = TimedController(mpc)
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
            "fallbacks": mpc.fallbacks,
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


def mpc_att_timings(seed: int, repeats: int = ATT_REPEATS) -> dict:
    """The attitude MPC over the nominal and the aggressive square (seeded noise): solve time (raw, and
    each solve's fastest of ``repeats`` identical flights, which takes out the time the process was
    not scheduled), iterations, failures, constraint shares; the PID inner loop's tracking beside."""
    config = AttitudeMpcConfig()
    out: dict = {
        "rate_hz": 250,
        "horizon": config.horizon,
        "dt_s": config.dt_s,
        "max_iter": config.max_iter,
        "repeats": repeats,
    }
    for name, square, with_ref in ATT_FLIGHTS:
        logs = [fly_square(square, seed, config, pass_reference=with_ref) for _ in range(max(repeats, 1))]
        log = logs[0]
        if any(lg.iterations != log.iterations for lg in logs[1:]):
            raise RuntimeError("identical flights solved different problems: the MPC is not deterministic")
        fastest = np.min([lg.solve_times_s for lg in logs], axis=0)
        iters = np.asarray(log.iterations)
        pid = fly_square(square, seed, None)
        out[name] = {
            "solves": log.solves,
            "failures": log.failures,
            "solve_ms": _ms(log.solve_times_s),
            "solve_ms_fastest_of_repeats": _ms(list(fastest)),
            "iterations": {
                "median": float(np.median(iters)),
                "p99": float(np.percentile(iters, 99)),
                "max": int(iters.max()),
            },
            "active_share": {k: round(v, 4) for k, v in kinds_share(log).items()},
            "tracking_rmse_m": round(log.tracking_rmse_m, 4),
            "pid_inner_tracking_rmse_m": round(pid.tracking_rmse_m, 4),
            "rates_max_dps": [round(float(v), 1) for v in np.degrees(log.rates_max_rps)],
            "height_rmse_m": round(log.height_rmse_m, 4),
            "pid_inner_height_rmse_m": round(pid.height_rmse_m, 4),
        }
    return out


def print_att_table(results: dict) -> None:
    print(
        f"attitude MPC at {results['rate_hz']} Hz, N = {results['horizon']} x {results['dt_s'] * 1e3:g} ms, "
        f"budget {results['max_iter']} iterations (solve ms: raw / fastest of {results['repeats']} flights)"
    )
    cols = ["square", "solves", "fail", "p50", "p99", "max", "p50*", "p99*", "max*", "it p50", "it p99",
            "it max", "rate", "motor", "tilt", "thrust", "rmse", "pid rmse", "z rmse", "pid z"]
    print(" ".join(f"{c:>10}" for c in cols))
    for name, _, _ in ATT_FLIGHTS:
        r = results[name]
        raw, fast = r["solve_ms"], r["solve_ms_fastest_of_repeats"]
        it, sh = r["iterations"], r["active_share"]
        row = [name, r["solves"], r["failures"], raw["median"], raw["p99"], raw["max"], fast["median"],
               fast["p99"], fast["max"], it["median"], it["p99"], it["max"], sh["rate"], sh["motor"],
               sh["tilt"], sh["thrust"], r["tracking_rmse_m"], r["pid_inner_tracking_rmse_m"],
               r["height_rmse_m"], r["pid_inner_height_rmse_m"]]
        print(" ".join(f"{v:>10.4g}" if isinstance(v, float) else f"{v:>10}" for v in row))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--mpc-att", action="store_true", help="only the attitude MPC's table")
    args = parser.parse_args()
    OUT_PATH.parent.mkdir(parents=True, exist_ok=True)
    if not args.mpc_att:
        results = run(args.horizons, args.seed)
        print_table(results)
        OUT_PATH.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {OUT_PATH}")
    att = mpc_att_timings(args.seed)
    print_att_table(att)
    ATT_OUT_PATH.write_text(json.dumps(att, indent=2) + "\n")
    print(f"wrote {ATT_OUT_PATH}")


if __name__ == "__main__":
    main()
