"""Plant-alone speed: simulated seconds per wall second at 1 kHz physics, no sockets.

Flies the paper's airframe near hover in a gusty 3 m/s wind with every sensor noise on and times
(a) one RK4 physics step, (b) one IMU frame = the sensors and HIL encoding of ``Plant.frame()`` plus the
four physics steps of ``Plant.advance()``. Prints a table and writes ``bench/out/plant.json``.
Each figure is the best of several repeats (the machine is shared); the median is kept too.

    python bench/bench_plant.py [--sim-s 10] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

from flightkit.airframe import load_airframe
from sitl.dynamics import PlantState, QuadrotorModel
from sitl.plant import Plant, PlantConfig
from sitl.wind import WindConfig

TARGET_FRAME_US = 150.0
OUT_PATH = Path(__file__).resolve().parent / "out" / "plant.json"


def _near_hover() -> tuple[PlantConfig, PlantState, tuple[float, float, float, float]]:
    airframe = load_airframe()
    w = airframe.hover_rotor_speed_radps
    c = w / airframe.rotor_speed_max_radps
    config = PlantConfig(airframe, wind=WindConfig(mean_ned_mps=(3.0, 1.0, 0.0)))
    state = PlantState(pos_ned_m=(0.0, 0.0, -500.0), rotor_speeds_radps=(w,) * 4, on_ground=False)
    return config, state, (c * 1.001, c, c * 0.999, c)


def time_steps(steps: int) -> float:
    """Microseconds per physics step."""
    config, state, commands = _near_hover()
    model = QuadrotorModel(config.airframe)
    wind = (3.0, 1.0, 0.2)
    start = time.perf_counter()
    for _ in range(steps):
        state = model.step(state, commands, 0.001, wind)
    return (time.perf_counter() - start) / steps * 1e6


def time_frames(frames: int) -> tuple[float, float]:
    """Microseconds per frame: (sensors + HIL encoding, physics steps)."""
    config, state, commands = _near_hover()
    plant = Plant(config, state)
    sensing = stepping = 0.0
    clock = time.perf_counter
    for _ in range(frames):
        t0 = clock()
        plant.frame()
        t1 = clock()
        plant.advance(commands)
        t2 = clock()
        sensing += t1 - t0
        stepping += t2 - t1
    return sensing / frames * 1e6, stepping / frames * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-s", type=float, default=10.0, help="simulated seconds per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    frames = round(args.sim_s * 250)
    step_runs = [time_steps(frames * 4) for _ in range(args.repeats)]
    frame_runs = [time_frames(frames) for _ in range(args.repeats)]
    totals = [s + p for s, p in frame_runs]
    best = min(range(args.repeats), key=lambda i: totals[i])
    sensing_us, stepping_us = frame_runs[best]
    frame_us = totals[best]
    result = {
        "physics_rate_hz": 1000,
        "imu_rate_hz": 250,
        "sim_s_per_repeat": args.sim_s,
        "repeats": args.repeats,
        "step_us": min(step_runs),
        "step_us_median": statistics.median(step_runs),
        "frame_us": frame_us,
        "frame_us_median": statistics.median(totals),
        "frame_sensors_encode_us": sensing_us,
        "frame_physics_us": stepping_us,
        "sim_s_per_wall_s": 4000.0 / frame_us,
        "sim_s_per_wall_s_median": 4000.0 / statistics.median(totals),
        "target_frame_us": TARGET_FRAME_US,
        "meets_target": frame_us < TARGET_FRAME_US,
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    rows = [
        ("physics step (RK4, 1 ms)", result["step_us"], result["step_us_median"], 1000.0 / result["step_us"]),
        ("frame: sensors + HIL encode", sensing_us, None, None),
        ("frame: 4 physics steps", stepping_us, None, None),
        ("IMU frame (4 ms sim)", frame_us, result["frame_us_median"], result["sim_s_per_wall_s"]),
    ]
    print(f"{'plant, no sockets':<30} {'best µs':>9} {'median µs':>10} {'sim s/wall s':>13}")
    for name, best_us, median_us, speed in rows:
        median_text = f"{median_us:10.1f}" if median_us is not None else f"{'':>10}"
        speed_text = f"{speed:13.1f}" if speed is not None else f"{'':>13}"
        print(f"{name:<30} {best_us:9.1f} {median_text} {speed_text}")
    verdict = "meets" if result["meets_target"] else "MISSES"
    print(f"target: IMU frame < {TARGET_FRAME_US:.0f} µs -> {verdict} it")
    OUT_PATH.parent.mkdir(parents=True, exist_ok=True)
    OUT_PATH.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {OUT_PATH}")


if __name__ == "__main__":
    main()
