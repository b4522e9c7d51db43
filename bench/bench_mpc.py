"""MPC solve times over the problems of a flight, for N = 10, 20, 40 (and the PID as tracking baseline).

Flies the square of ``gcs fly-square`` (10 m at 2 m/s, 5 m altitude, stopping at each corner) on the
real plant and the real flight core in one process (:mod:`bench.sim_flight`: sitl's physics and
sensors, the autopilot's EKF, commander, controllers and inner loop), so every QP is one the vehicle
meets. Reports median / p95 / p99 / max solve time (wall clock around OSQP update + solve, as the MPC
measures it), iterations, failures, fallbacks, the whole 50 Hz update time, and the straight-leg
cross-track RMSE and takeoff on truth. Writes ``bench/out/mpc.json``.

The attitude MPC (``--controller mpc-att``, CTRL_TYPE 3: the PID position loop, the attitude MPC as
vehicle level with the PID inner loop as fallback) flies the same square through the same flight
core and has its own table and ``bench/out/mpc_att.json``: every solve's time and iterations at
250 Hz and its horizon, failures, fallbacks, the share of solves with each kind of bound active, and
the tracking; ``--mpc-att`` runs only that part. It flies ``--repeats`` identical flights (3) and
also reports each solve's fastest time over them.

    .venv/bin/python -m bench.bench_mpc [--horizons 10 20 40] [--seed 1] [--mpc-att] [--repeats 3]

The machine is shared: tails (p99, max) include time the process was not scheduled.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.control import Fallback, MpcPositionController, PidPositionController
from autopilot.control.mpc_attitude import AttitudeMpcConfig, ConstraintKind, kind_names
from autopilot.topics import AttitudeThrustSetpoint, EstimatedState, ReferenceHorizon, TorqueThrustSetpoint
from bench.sim_flight import FlightRecord, SquareFlight, flight_core, fly_square
from flightkit.controllers import controller_info
from gcs.metrics import (
    CORNER_EXCLUSION_M,
    LAND_PHASE,
    LEG_PHASES,
    TAKEOFF_PHASE,
    cross_track_m,
    near_corners,
    square_corners_ne,
    step_response,
)

OUT_PATH = Path(__file__).with_name("out") / "mpc.json"
ATT_OUT_PATH = Path(__file__).with_name("out") / "mpc_att.json"


@dataclass
class UpdateTimes:
    """Wall-clock times of a position controller's ``update`` calls, and of the MPC's solves in them."""

    update_s: list[float] = field(default_factory=list)
    solve_s: list[float] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)

    def time_pid(self, pid: PidPositionController) -> None:
        """Time every ``update`` of ``pid`` (benchmark only: wraps the method of this one object)."""
        inner = pid.update

        def update(state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint:
            t0 = time.perf_counter()
            out = inner(state, ref)
            self.update_s.append(time.perf_counter() - t0)
            return out

        pid.update = update  # type: ignore[method-assign]

    def time_mpc(self, flown: Fallback) -> None:
        """Time every ``update`` of ``flown`` (the MPC with its PID fallback, as the registry builds it)
        and keep the solve time and iterations of each QP its MPC solved or tried."""
        inner, mpc = flown.update, flown.primary
        assert isinstance(mpc, MpcPositionController)

        def update(state: EstimatedState, ref: ReferenceHorizon) -> AttitudeThrustSetpoint:
            tried = mpc.solves + mpc.solve_failures
            t0 = time.perf_counter()
            out = inner(state, ref)
            self.update_s.append(time.perf_counter() - t0)
            if mpc.solves + mpc.solve_failures > tried:
                self.solve_s.append(mpc.last_solve_time_s)
                self.iterations.append(mpc.last_iterations)
            return out

        flown.update = update  # type: ignore[method-assign]

    def time_mpc_att(self, flown: Fallback) -> list[str]:
        """Time every ``update`` of ``flown`` (the attitude MPC with the PID inner loop as fallback)
        and keep each QP's solve time and iterations; returns the list the active kinds of bound of
        every solve are appended to (one entry per kind per solve)."""
        inner, mpc = flown.update, flown.primary
        active: list[str] = []

        def update(state: EstimatedState, sp: AttitudeThrustSetpoint) -> TorqueThrustSetpoint:
            tried = mpc.solver_stats().solves
            t0 = time.perf_counter()
            out = inner(state, sp)
            self.update_s.append(time.perf_counter() - t0)
            stats = mpc.solver_stats()
            if stats.solves > tried:
                self.solve_s.append(stats.last_solve_time_s)
                self.iterations.append(stats.last_iterations)
                active.extend(stats.active_constraints)
            return out

        flown.update = update  # type: ignore[method-assign]
        return active


def _ms(values: list[float]) -> dict[str, float]:
    a = np.asarray(values) * 1e3
    out = {k: round(float(np.percentile(a, p)), 4) for k, p in (("median", 50), ("p95", 95), ("p99", 99))}
    return out | {"max": round(float(a.max()), 4)}


def _tracking(record: FlightRecord, flight: SquareFlight) -> dict[str, float | None]:
    """Straight-leg cross-track error and takeoff step response on the true position (gcs.metrics)."""
    t, pos, phase = record.array("time_s"), record.array("truth_pos_ned_m"), record.array("phase")
    corners = square_corners_ne(flight.side_m)
    legs = np.isin(phase, LEG_PHASES)
    ne = pos[legs, :2]
    straight = cross_track_m(ne, corners)[~near_corners(ne, corners, CORNER_EXCLUSION_M)]
    window = (legs | (phase == TAKEOFF_PHASE)) & (np.cumsum(phase == LAND_PHASE) == 0)
    step = step_response(t[window], -pos[window, 2], flight.alt_m)
    return {
        "completed": record.completed,
        "cross_track_rmse_m": round(float(np.sqrt(np.mean(straight**2))), 5),
        "cross_track_max_m": round(float(straight.max()), 5),
        "takeoff_t95_s": None if step.rise_time_s is None else round(step.rise_time_s, 3),
        "takeoff_overshoot_pct": None if step.overshoot_pct is None else round(step.overshoot_pct, 2),
    }


def run(horizons: list[int], seed: int) -> dict:
    flight = SquareFlight(seed=seed)
    results: dict = {"machine": platform.processor() or platform.machine(), "seed": seed}
    core, times = flight_core(CTRL_TYPE=controller_info("pid").ctrl_type), UpdateTimes()
    times.time_pid(core.controller("pid").position)  # type: ignore[arg-type]
    record = fly_square(core, flight)
    results["pid"] = {"update_ms": _ms(times.update_s), **_tracking(record, flight)}
    results["mpc"] = {}
    for n in horizons:
        core, times = flight_core(CTRL_TYPE=controller_info("mpc").ctrl_type, LMPC_HORIZON=n), UpdateTimes()
        flown = core.controller("mpc").position  # Fallback(MPC, PID), as the registry builds it
        times.time_mpc(flown)  # type: ignore[arg-type]
        record = fly_square(core, flight)
        iters = np.asarray(times.iterations)
        results["mpc"][str(n)] = {
            "solves": len(times.solve_s),
            "solve_ms": _ms(times.solve_s),
            "update_ms": _ms(times.update_s),
            "iterations": {
                "median": float(np.median(iters)),
                "p95": float(np.percentile(iters, 95)),
                "p99": float(np.percentile(iters, 99)),
                "max": int(iters.max()),
            },
            "solve_failures": flown.primary.solve_failures,
            "fallbacks": flown.fallbacks,
            **_tracking(record, flight),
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


def _mpc_att_flight(flight: SquareFlight) -> tuple[UpdateTimes, list[str], Fallback, FlightRecord]:
    """One square with mpc-att: the timings, the active kinds of every solve, the composition flown."""
    core, times = flight_core(CTRL_TYPE=controller_info("mpc-att").ctrl_type), UpdateTimes()
    flown = core.controller("mpc-att").vehicle  # Fallback(attitude MPC, PID inner loop), as built
    active = times.time_mpc_att(flown)  # type: ignore[arg-type]
    record = fly_square(core, flight)
    return times, active, flown, record  # type: ignore[return-value]


def mpc_att_timings(seed: int, repeats: int) -> dict:
    """The attitude MPC (``mpc-att``, CTRL_TYPE 3) over the square: every solve's time, iterations and
    active kinds of bound, at 250 Hz and its horizon; fallbacks and tracking on truth beside.

    The flight is flown ``repeats`` times: one seed is one flight, so each solve is the same problem
    every time (checked: the same iterations), and its fastest time over the flights is its cost
    without the time the shared machine did not run the process (``fastest_solve_ms``; ``solve_ms`` is
    the first flight's, raw)."""
    config = AttitudeMpcConfig()
    flight = SquareFlight(seed=seed)
    flights = [_mpc_att_flight(flight) for _ in range(max(repeats, 1))]
    times, active, flown, record = flights[0]
    for other, _, _, _ in flights[1:]:
        if other.iterations != times.iterations:
            raise RuntimeError("repeated mpc-att flights solved different problems")
    fastest = np.min([t.solve_s for t, _, _, _ in flights], axis=0)
    iters = np.asarray(times.iterations)
    solves = len(times.solve_s)
    stats = flown.solver_stats()
    return {
        "seed": seed,
        "rate_hz": 250,
        "horizon": config.horizon,
        "dt_s": config.dt_s,
        "max_iter": config.max_iter,
        "repeats": len(flights),
        "solves": solves,
        "solve_ms": _ms(times.solve_s),
        "fastest_solve_ms": _ms(list(fastest)),
        "update_ms": _ms(times.update_s),
        "iterations": {
            "median": float(np.median(iters)),
            "p99": float(np.percentile(iters, 99)),
            "max": int(iters.max()),
        },
        "solve_failures": stats.failures,
        "fallbacks": flown.fallbacks,
        "active_share": {k: round(active.count(k) / solves, 4) for k in kind_names(~ConstraintKind.NONE)},
        **_tracking(record, flight),
    }


def print_att_table(r: dict) -> None:
    s, it, sh = r["solve_ms"], r["iterations"], r["active_share"]
    print(
        f"attitude MPC at {r['rate_hz']} Hz, N = {r['horizon']} x {r['dt_s'] * 1e3:g} ms, budget "
        f"{r['max_iter']} iterations: {r['solves']} solves, solve ms p50 {s['median']:.4f} "
        f"p99 {s['p99']:.4f} max {s['max']:.4f}; iterations p50 {it['median']:g} p99 {it['p99']:g} "
        f"max {it['max']}; "
        f"failures {r['solve_failures']}, fallbacks {r['fallbacks']}"
    )
    f = r["fastest_solve_ms"]
    print(
        f"fastest of {r['repeats']} identical flights per solve: p50 {f['median']:.4f} p99 {f['p99']:.4f} "
        f"max {f['max']:.4f} ms"
    )
    print("active share: " + ", ".join(f"{k} {v:.2%}" for k, v in sh.items()))
    print(
        f"cross-track rmse {r['cross_track_rmse_m']:.4f} m, max {r['cross_track_max_m']:.4f} m, "
        f"takeoff t95 {r['takeoff_t95_s']} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--mpc-att", action="store_true", help="only the attitude MPC's table")
    parser.add_argument(
        "--repeats", type=int, default=3, help="identical mpc-att flights, for each solve's fastest time"
    )
    args = parser.parse_args()
    OUT_PATH.parent.mkdir(parents=True, exist_ok=True)
    if not args.mpc_att:
        results = run(args.horizons, args.seed)
        print_table(results)
        OUT_PATH.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {OUT_PATH}")
    att = mpc_att_timings(args.seed, args.repeats)
    print_att_table(att)
    ATT_OUT_PATH.write_text(json.dumps(att, indent=2) + "\n")
    print(f"wrote {ATT_OUT_PATH}")


if __name__ == "__main__":
    main()
