"""Cost of the estimator's calls on this machine: predict (250 Hz) and each sensor update.

Flies the 10 m square on the real plant and flight core (:mod:`bench.sim_flight`), keeps every IMU
frame's samples as the plant's sensors gave them, then feeds them to a fresh
:class:`autopilot.estimation.NavigationEkf` one call per sensor, timing every call after alignment
and the first GPS fix. Prints a table (median / p95 / p99 / max in µs) and writes
``bench/out/ekf.json``.

Run from the repository root: ``.venv/bin/python -m bench.bench_ekf [--seconds 60] [--seed 1]``.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from autopilot.estimation import EkfConfig, NavigationEkf
from autopilot.estimation.origin import LocalOrigin
from bench.sim_flight import SquareFlight, flight_core, fly_square
from flightkit.simclock import USEC_PER_S

OUT_PATH = Path(__file__).resolve().parent / "out" / "ekf.json"
TARGET_US = {"predict": 100.0, "fuse_gps": 200.0, "fuse_baro": 200.0, "fuse_mag": 200.0}


def _timed(samples: list[float], call: Callable[[], object]) -> None:
    start = time.perf_counter_ns()
    call()
    samples.append((time.perf_counter_ns() - start) / 1000.0)


def measure(seconds: float, seed: int) -> dict[str, list[float]]:
    """Per-call durations (µs) of every estimator entry point over the first ``seconds`` of a flight."""
    frames = fly_square(flight_core(), SquareFlight(seed=seed, max_sim_s=seconds), keep_frames=True).frames
    config = EkfConfig()
    ekf, origin = NavigationEkf(config), LocalOrigin(config)
    names = ("predict", "fuse_gps", "fuse_baro", "fuse_mag", "state", "health", "imu_frame")
    durations: dict[str, list[float]] = {name: [] for name in names}
    gc.collect()
    for fix, frame in frames:
        gps = None if fix is None else origin.on_fix(fix, float(ekf.state().pos_ned_m[2]))
        warm = ekf.health.position_valid
        frame_start = time.perf_counter_ns()
        _timed(durations["predict"], lambda imu=frame.imu: ekf.predict(imu))
        if frame.baro is not None:
            _timed(durations["fuse_baro"], lambda baro=frame.baro: ekf.fuse_baro(baro))
        if frame.mag is not None:
            _timed(durations["fuse_mag"], lambda mag=frame.mag: ekf.fuse_mag(mag))
        if gps is not None:
            _timed(durations["fuse_gps"], lambda gps=gps: ekf.fuse_gps(gps))
        _timed(durations["state"], ekf.state)
        durations["imu_frame"].append((time.perf_counter_ns() - frame_start) / 1000.0)
        _timed(durations["health"], lambda: ekf.health)
        if not warm:  # alignment and the first fix are not the steady path
            for samples in durations.values():
                samples.clear()
    return durations


def summarise(durations: dict[str, list[float]]) -> dict[str, dict[str, float]]:
    """Median, p95, p99, max (µs) and count per call."""
    stats = {}
    for name, samples in durations.items():
        a = np.asarray(samples)
        stats[name] = {
            "count": int(a.size),
            "median_us": float(np.median(a)),
            "p95_us": float(np.percentile(a, 95)),
            "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max()),
        }
    return stats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seconds", type=float, default=60.0,
        help="simulated time at most (s; the square starts at 20 s and lands by about 60 s)"
    )
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    stats = summarise(measure(args.seconds, args.seed))

    print(f"{'call':<10} {'count':>6} {'median':>8} {'p95':>8} {'p99':>8} {'max':>8}  (µs)  target")
    for name, s in stats.items():
        target = TARGET_US.get(name)
        verdict = "" if target is None else f"< {target:.0f} {'ok' if s['median_us'] < target else 'MISSED'}"
        print(
            f"{name:<10} {s['count']:>6} {s['median_us']:>8.1f} {s['p95_us']:>8.1f} {s['p99_us']:>8.1f} "
            f"{s['max_us']:>8.1f}  {verdict}"
        )
    frame_us = stats["imu_frame"]["median_us"]
    frame_period_us = USEC_PER_S / EkfConfig().imu_rate_hz
    print(f"estimator load: {frame_us / frame_period_us * 100:.1f} % of one core in real time (median frame)")

    OUT_PATH.parent.mkdir(parents=True, exist_ok=True)
    report = {
        "benchmark": "ekf",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "simulated_s": args.seconds,
        "seed": args.seed,
        "targets_us": TARGET_US,
        "calls": stats,
    }
    OUT_PATH.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {OUT_PATH}")


if __name__ == "__main__":
    main()
