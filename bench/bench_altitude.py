"""Altitude hold against the ground, measured from outside the project's ground station.

For each seed, two flights of the MPC square (10 m side, 5 m up, 2 m/s) on a fresh sitl + autopilot
(:class:`launcher.stack.Stack`, as ``flystack`` starts them):

1. **Outside**: a plain pymavlink client on the GCS link (:mod:`bench.outside_client`) flies it by
   itself: waits for home and the pre-arm checks, sets CTRL_TYPE (MPC) and MIS_LAUNCH_GRID 1 s,
   uploads the seven items with MISSION_ITEM_INT (its own flat-earth corners around HOME_POSITION),
   arms at vehicle time 18.5 s and sends MISSION_START at 19.1 s (the climb starts at 20 s, as
   ``gcs fly-square`` does it).
2. **Project**: ``gcs fly-square --seed N`` flies it, while the same pymavlink code listens on the
   API link.

Both are measured the same way, on the relayed truth (HIL_STATE_QUATERNION) alone: the true height
above the true takeoff point (the truth at arming), its maximum, and its RMSE against 5 m while the
current item is a corner of the square (``legs``), and on those legs away from the corners
(``straight``: more than 1.5 m from each, as the project's straight-leg metrics). The project's
``alt_legs_rmse_m`` (summary.json) is set beside the outside figure of the same flight. Nothing of
``gcs`` is used by the measurement or the outside client.

    python -m bench.bench_altitude [--seeds 7000-7011] [--out bench/out/altitude]

Prints the per-seed table and writes ``OUT/altitude.json``; exits 1 if a "Done when" of the
altitude issue fails (every outside flight reaches 95 % of 5 m with straight-leg RMSE ≤ 0.08 m,
the project's metric within 1 cm of the outside measurement of the same flight).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import statistics
import sys
import threading
from dataclasses import asdict, dataclass
from pathlib import Path

from bench.outside_client import FLIGHT_TIMEOUT_S, LEG_ITEMS, OutsideClient, SquareSpec, Track, listen, ned
from launcher.stack import Stack

SQUARE = SquareSpec(10.0, 5.0, 2.0)
SIDE_M, ALT_M, SPEED_MPS = SQUARE.side_m, SQUARE.alt_m, SQUARE.speed_mps
ARM_AT_S, START_AT_S = 18.5, 19.1  # vehicle time: the launch grid (1 s) then climbs at 20 s
LAUNCH_GRID_S = 1.0
CORNER_EXCLUSION_M = 1.5
RISE_FRACTION = 0.95
RMSE_MAX_M = 0.08
AGREEMENT_M = 0.01
CTRL_TYPE_MPC = 1
OUT_DIR = Path(__file__).resolve().parent / "out" / "altitude"


@dataclass(frozen=True)
class Measured:
    """Truth-only figures of one flight."""

    max_height_m: float
    reached_95pct: bool
    legs_rmse_m: float
    straight_rmse_m: float


def measure(track: Track) -> Measured:
    """Height above the true takeoff point, on the legs and the straight legs."""
    if track.takeoff is None:
        raise RuntimeError("never armed")
    corners = SQUARE.corners_ne_m[:-1]
    heights, legs, straight = [], [], []
    for _, lat, lon, alt, item in track.truth:
        north, east, down = ned(lat, lon, alt, track.takeoff)
        heights.append(-down)
        if item in LEG_ITEMS:
            legs.append(-down - ALT_M)
            if all(math.hypot(north - n, east - e) > CORNER_EXCLUSION_M for n, e in corners):
                straight.append(-down - ALT_M)

    def rmse(errors: list[float]) -> float:
        return math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else math.nan

    top = max(heights) if heights else math.nan
    return Measured(top, top >= RISE_FRACTION * ALT_M, rmse(legs), rmse(straight))


async def outside_flight(run_dir: Path, seed: int) -> Measured:
    """The outside client flies the square on a fresh stack."""
    async with Stack(run_dir, controller="mpc", seed=seed) as stack:
        client = OutsideClient(stack.gcs_url, SQUARE)
        try:
            track = await asyncio.to_thread(client.fly, CTRL_TYPE_MPC, ARM_AT_S, START_AT_S, LAUNCH_GRID_S)
        finally:
            client.link.close()
    return measure(track)


async def project_flight(run_dir: Path, seed: int) -> tuple[Measured, float | None]:
    """``gcs fly-square`` flies the square; the outside listener on the API link measures it too."""
    out = run_dir / "flight"
    args = ["fly-square", "--side", str(SIDE_M), "--alt", str(ALT_M), "--speed", str(SPEED_MPS),
            "--controller", "mpc", "--seed", str(seed), "--out", str(out)]
    args += ["--timeout", str(FLIGHT_TIMEOUT_S)]
    track, stop = Track(), threading.Event()
    async with Stack(run_dir / "stack", controller="mpc", seed=seed) as stack:
        listener = asyncio.create_task(asyncio.to_thread(listen, stack.api_url, track, stop))
        try:
            status = await stack.run_gcs(args)
        finally:
            stop.set()
            await listener
    if status != 0:
        raise RuntimeError(f"gcs fly-square exited {status}")
    metrics = json.loads((out / "summary.json").read_text())["metrics"]
    return measure(track), metrics["alt_legs_rmse_m"]


def _seeds(text: str) -> list[int]:
    first, _, last = text.partition("-")
    return list(range(int(first), int(last or first) + 1))


async def main_async(seeds: list[int], out_dir: Path) -> int:
    rows = []
    print(f"{'seed':>5} {'max m':>6} {'95%':>4} {'legs':>6} {'straight':>8} | {'proj max':>8} {'legs':>6} "
          f"{'summary':>7} {'diff':>7}")
    for seed in seeds:
        outside = await outside_flight(out_dir / f"{seed}" / "outside", seed)
        project, summary = await project_flight(out_dir / f"{seed}" / "project", seed)
        diff = abs(summary - project.legs_rmse_m) if summary is not None else math.nan
        rows.append({"seed": seed, "outside": asdict(outside), "project": asdict(project),
                     "summary_alt_legs_rmse_m": summary, "summary_minus_outside_m": diff})
        print(f"{seed:>5} {outside.max_height_m:6.3f} {'yes' if outside.reached_95pct else 'NO':>4} "
              f"{outside.legs_rmse_m:6.3f} {outside.straight_rmse_m:8.3f} | {project.max_height_m:8.3f} "
              f"{project.legs_rmse_m:6.3f} {summary if summary is not None else math.nan:7.3f} {diff:7.4f}",
              flush=True)
    ok = all(r["outside"]["reached_95pct"] and r["outside"]["straight_rmse_m"] <= RMSE_MAX_M for r in rows)
    agree = all(r["summary_minus_outside_m"] <= AGREEMENT_M for r in rows)
    straight = [r["outside"]["straight_rmse_m"] for r in rows]
    median, worst = statistics.median(straight), max(straight)
    print(f"outside straight-leg RMSE: median {median:.3f} m, max {worst:.3f} m "
          f"(target <= {RMSE_MAX_M} m on every seed, all reaching 95 %: {'yes' if ok else 'NO'}); "
          f"summary.json within {AGREEMENT_M} m of the outside measurement: {'yes' if agree else 'NO'}")
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "altitude.json").write_text(json.dumps({"rows": rows, "done": ok and agree}, indent=2) + "\n")
    return 0 if ok and agree else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench_altitude", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=_seeds, default=_seeds("7000-7011"), help="FIRST-LAST (7000-7011)")
    parser.add_argument("--out", type=Path, default=OUT_DIR, help="run folders and altitude.json")
    args = parser.parse_args(argv)
    return asyncio.run(main_async(args.seeds, args.out))


if __name__ == "__main__":
    sys.exit(main())
