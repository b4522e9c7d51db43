"""Full-stack speed: simulated seconds per wall second of the three real processes, lockstep, unthrottled.

Four measurements, each with the real ``sitl``, ``autopilot`` (and ``gcs``) on loopback UDP, started
through :class:`launcher.stack.Stack` as ``flystack`` starts them:

1. **Flight** per controller (``--repeat`` times; the median is judged against the target):
   ``gcs fly-square`` flies the square. The flight's real-time factor is
   ``sim_duration_s / wall_duration_s`` of its ``summary.json`` (the ground station's own figure);
   the whole run's adds the pre-flight (process start, imports, alignment) and the post-flight
   (plots): the plant's final simulated time over the wall time from start to stop.
2. **Plant + autopilot, no ground station**: a bare listener on the GCS port (pymavlink, no logs)
   reads how fast the autopilot's ``time_boot_ms`` advances, first on the ground, disarmed, then
   hovering after ARM + NAV_TAKEOFF (to MIS_TAKEOFF_ALT), for each pair of
   ``sitl --imu-rate-hz / --physics-rate-hz``.
3. **Hand-over**: the real ``sitl`` answered by this process as fast as it can (a do-nothing
   autopilot), both on one CPU and on two: the wall time per frame is the plant's frame plus the
   two hand-overs, so the difference shows what a hand-over between CPUs costs (what the launcher
   avoids by giving the plant and the autopilot one CPU).
4. **Profile** (``--profile-s S``, needs ``py-spy`` on the PATH or next to the interpreter): one more
   MPC flight with ``py-spy record --gil`` on each process for S wall seconds of the mission, the
   samples summed into the parts of the 250 Hz path (plant physics, MAVLink codec, EKF, MPC, ...).

Each measurement also reads every process's CPU time (user + system, from ``/proc``) per simulated
second, and how many CPUs other users kept busy meanwhile (the machine is shared: a figure taken
under load says so). Prints tables and writes ``bench/out/stack.json``.

    python -m bench.bench_stack [--controllers mpc,pid] [--repeat 1] [--rates 250/1000,200/1000,250/500]
                                [--window-s 4] [--handover-frames 2000] [--profile-s 4] [--seed 0]
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import contextlib
import json
import math
import os
import platform
import re
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flightkit.addresses import LinkAddress, parse_link
from flightkit.controllers import COMPARISON, DEFAULT_CONTROLLER, controller_names
from flightkit.transport import MavlinkUdp, mavlink
from launcher.cpus import cpu_split
from launcher.ports import free_udp_ports
from launcher.process import Component
from launcher.stack import READY_TIMEOUT_S, Stack

OUT_PATH = Path(__file__).resolve().parent / "out" / "stack.json"
TARGET_RTF = 10.0
GOAL_RTF = 30.0
FLIGHT_TIMEOUT_S = 300.0
PREARM_TIMEOUT_S = 60.0
CPU_POLL_S = 0.2
_CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")
_SIM_TIME = re.compile(r"stopped: sim time ([0-9.]+) s")

PROFILE_PARTS: list[tuple[str, tuple[str, ...]]] = [
    # (part, path fragments of the innermost frame that decides it); the first match from the leaf wins
    ("MAVLink codec (pymavlink)", ("pymavlink/",)),
    ("MPC + OSQP", ("control/mpc", "osqp/")),
    ("EKF (+ filterpy)", ("estimation/", "filterpy/")),
    ("plant physics", ("sitl/dynamics", "sitl/motors", "sitl/mixer", "sitl/ground", "sitl/wind",
                       "sitl/rotation")),
    ("plant sensors + HIL encode", ("sitl/sensors/", "sitl/hil_messages", "sitl/plant")),
    ("plant lockstep bridge", ("sitl/bridge",)),
    ("PID, attitude, rate, allocation", ("autopilot/control/",)),
    ("navigation (commander, reference)", ("autopilot/navigation/",)),
    ("telemetry + services", ("autopilot/telemetry", "autopilot/services/")),
    ("autopilot frame wiring", ("autopilot/hil", "autopilot/app", "autopilot/flight")),
    ("gcs logs (tlog, csv)", ("gcs/tlog", "gcs/csvlog")),
    ("gcs monitor + progress", ("gcs/monitor", "gcs/progress", "gcs/fly_square", "gcs/metrics")),
    ("gcs client (connection, fan-out)", ("gcs/client/",)),
    ("UDP transport + asyncio", ("flightkit/transport", "asyncio/", "selectors")),
]


# ------------------------------------------------------------------------------------------ CPU time
def _cpu_s(pid: int) -> tuple[float, float] | None:
    """(user, system) CPU seconds of a live process, None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rpartition(")")[2].split()
    return int(fields[11]) / _CLOCK_TICKS_PER_S, int(fields[12]) / _CLOCK_TICKS_PER_S


@dataclass
class CpuWatch:
    """Polls the CPU time of every process of a :class:`Stack` while it runs; keeps the newest."""

    stack: Stack
    latest: dict[str, tuple[float, float]] = field(default_factory=dict)

    async def run(self) -> None:
        """Poll until cancelled."""
        while True:
            self.poll()
            await asyncio.sleep(CPU_POLL_S)

    def poll(self) -> dict[str, tuple[float, float]]:
        """Read every live component now; returns the newest reading of each."""
        for component in self.stack.components:
            if component.process is not None and (cpu := _cpu_s(component.process.pid)) is not None:
                self.latest[component.name] = cpu
        return dict(self.latest)


def _cpu_per_sim_s(
    before: dict[str, tuple[float, float]], after: dict[str, tuple[float, float]], sim_s: float
) -> dict[str, dict[str, float]]:
    """CPU milliseconds (user, system) per simulated second of each process between two readings."""
    out = {}
    for name, (user, system) in after.items():
        user0, system0 = before.get(name, (0.0, 0.0))
        out[name] = {
            "user_ms_per_sim_s": round((user - user0) / sim_s * 1e3, 1),
            "sys_ms_per_sim_s": round((system - system0) / sim_s * 1e3, 1),
        }
    return out


def _machine_busy_s() -> float:
    """CPU seconds the whole machine has spent busy (not idle, not waiting for I/O) since boot."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return (sum(fields[:8]) - fields[3] - fields[4]) / _CLOCK_TICKS_PER_S


def _own_cpu_s() -> float:
    times = os.times()
    return times.user + times.system


def _other_load(busy0: float, own0: float, stack_cpu_s: float, wall_s: float) -> float:
    """CPUs kept busy on average by work other than this benchmark and its stack (other users)."""
    other_s = _machine_busy_s() - busy0 - (_own_cpu_s() - own0) - stack_cpu_s
    return round(max(other_s, 0.0) / wall_s, 2)


def _final_sim_s(sitl_log: Path) -> float | None:
    match = _SIM_TIME.search(sitl_log.read_text(errors="replace")) if sitl_log.exists() else None
    return float(match.group(1)) if match else None


def _rate_args(imu_hz: float, physics_hz: float) -> list[str]:
    return ["--imu-rate-hz", f"{imu_hz:g}", "--physics-rate-hz", f"{physics_hz:g}"]


# -------------------------------------------------------------------------------------- 1. flights
async def fly(controller: str, seed: int, run_dir: Path, profile_s: float = 0.0) -> dict[str, Any]:
    """Fly the square once; real-time factors, CPU per simulated second and the tracking metrics."""
    started_s, busy0, own0 = time.monotonic(), _machine_busy_s(), _own_cpu_s()
    async with Stack(run_dir, controller=controller, seed=seed) as stack:
        cpu = CpuWatch(stack)
        watcher = asyncio.create_task(cpu.run())
        profiler = asyncio.create_task(_profile(stack, run_dir, profile_s)) if profile_s > 0 else None
        try:
            code = await stack.run_gcs([
                "fly-square", "--controller", controller, "--seed", str(seed), "--out", str(run_dir),
                "--timeout", f"{FLIGHT_TIMEOUT_S:g}",
            ])
        finally:
            watcher.cancel()
            profile = await profiler if profiler is not None else None
    whole_wall_s = time.monotonic() - started_s
    stack_cpu_s = sum(user + system for user, system in cpu.latest.values())
    other_load = _other_load(busy0, own0, stack_cpu_s, whole_wall_s)
    summary = json.loads((run_dir / "summary.json").read_text())
    sim_total_s = _final_sim_s(run_dir / "sitl.log")
    metrics = summary.get("metrics") or {}
    result = {
        "controller": controller,
        "exit_status": code,
        "flight_sim_s": summary["sim_duration_s"],
        "flight_wall_s": summary["wall_duration_s"],
        "flight_rtf": summary["realtime_factor"],
        "whole_run_sim_s": sim_total_s,
        "whole_run_wall_s": round(whole_wall_s, 2),
        "whole_run_rtf": round(sim_total_s / whole_wall_s, 2) if sim_total_s else None,
        "cpu_per_sim_s": _cpu_per_sim_s({}, cpu.latest, sim_total_s) if sim_total_s else None,
        "other_load_cpus": other_load,
        "metrics": {
            k: metrics.get(k)
            for k in ("cross_track_straight_rmse_m", "est_cross_track_straight_rmse_m", "ekf_pos_rmse_m")
        },
    }
    if profile is not None:
        result["profile"] = profile
    return result


# ---------------------------------------------------------------------- 2. plant + autopilot only
class Listener:
    """A bare MAVLink peer on the GCS port: the vehicle's clock, armed and landed state; sends commands."""

    def __init__(self) -> None:
        self.link: MavlinkUdp | None = None
        self.sim_s = -1.0
        self.prearm_ok = False
        self.landed_state = 0
        self.acks: dict[int, int] = {}

    async def open(self, url: str) -> None:
        """Listen on ``url`` (udpin)."""
        self.link = await MavlinkUdp.open(parse_link(url), 255, 190, self._on_message)

    def _on_message(self, msg: mavlink.MAVLink_message, _link: MavlinkUdp) -> None:
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.sim_s = msg.time_boot_ms / 1e3
        elif kind == "SYS_STATUS":
            self.prearm_ok = bool(msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "COMMAND_ACK":
            self.acks[msg.command] = msg.result

    async def command(self, command: int, *params: float) -> None:
        """COMMAND_LONG to system 1 until it is acknowledged ACCEPTED (RuntimeError otherwise)."""
        assert self.link is not None
        self.acks.pop(command, None)
        p = [*params, *([0.0] * (7 - len(params)))]
        for _ in range(50):
            self.link.mav.command_long_send(1, 1, command, 0, *p)
            await asyncio.sleep(0.1)
            if command in self.acks:
                break
        if self.acks.get(command) != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"command {command} answered {self.acks.get(command)}")

    async def heartbeats(self) -> None:
        """1 Hz GCS HEARTBEAT, so the autopilot's data-link watch is content."""
        assert self.link is not None
        while True:
            self.link.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            await asyncio.sleep(1.0)

    async def until(self, check: Any, timeout_s: float, what: str) -> None:
        """Poll ``check()`` until true; TimeoutError after ``timeout_s`` wall seconds."""
        deadline = time.monotonic() + timeout_s
        while not check():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} within {timeout_s:g} s")
            await asyncio.sleep(0.05)


async def _window(listener: Listener, cpu: CpuWatch, window_s: float) -> dict[str, Any]:
    """Real-time factor and CPU per simulated second over ``window_s`` wall seconds."""
    cpu0, sim0, wall0 = cpu.poll(), listener.sim_s, time.monotonic()
    busy0, own0 = _machine_busy_s(), _own_cpu_s()
    await asyncio.sleep(window_s)
    cpu1, sim1, wall1 = cpu.poll(), listener.sim_s, time.monotonic()
    sim_s = sim1 - sim0
    stack_cpu_s = sum(u1 + s1 - sum(cpu0.get(name, (0.0, 0.0))) for name, (u1, s1) in cpu1.items())
    return {
        "sim_s": round(sim_s, 3),
        "wall_s": round(wall1 - wall0, 3),
        "rtf": round(sim_s / (wall1 - wall0), 2),
        "cpu_per_sim_s": _cpu_per_sim_s(cpu0, cpu1, sim_s) if sim_s > 0 else None,
        "other_load_cpus": _other_load(busy0, own0, stack_cpu_s, wall1 - wall0),
    }


async def no_gcs(
    controller: str, seed: int, imu_hz: float, physics_hz: float, window_s: float, run_dir: Path
) -> dict[str, Any]:
    """Plant + autopilot with a bare listener: the RTF on the ground (disarmed) and in a hover."""
    sitl_args = _rate_args(imu_hz, physics_hz)
    async with Stack(run_dir, controller=controller, seed=seed, sitl_args=sitl_args) as stack:
        listener = Listener()
        await listener.open(stack.gcs_url)
        cpu = CpuWatch(stack)
        beats = asyncio.create_task(listener.heartbeats())
        try:
            await listener.until(lambda: listener.prearm_ok, PREARM_TIMEOUT_S, "pre-arm OK")
            ground = await _window(listener, cpu, window_s)
            await listener.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            await listener.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))  # MIS_TAKEOFF_ALT
            in_air = mavlink.MAV_LANDED_STATE_IN_AIR
            await listener.until(lambda: listener.landed_state == in_air, PREARM_TIMEOUT_S, "hover")
            hover = await _window(listener, cpu, window_s)
        finally:
            beats.cancel()
            assert listener.link is not None
            listener.link.close()
    return {"controller": controller, "imu_rate_hz": imu_hz, "physics_rate_hz": physics_hz,
            "ground": ground, "hover": hover}


# -------------------------------------------------------------------------------------- 3. hand-over
async def handover(frames: int, run_dir: Path) -> dict[str, Any]:
    """Wall µs per frame of the real plant answered at once by this process, on one CPU and on two."""
    split = cpu_split()
    if split is None:
        return {"error": "one CPU: nothing to compare"}
    pair_cpu, others = split
    own_cpus = os.sched_getaffinity(0)
    (port,) = free_udp_ports(1)
    result: dict[str, Any] = {"frames": frames}
    for placement, peer_cpus in (("one CPU", pair_cpu), ("two CPUs", others)):
        sitl = Component(
            "sitl", "sitl", ["--listen", f"127.0.0.1:{port}", "--speed", "0"], run_dir / "handover-sitl.log",
            cpus=pair_cpu,
        )
        await sitl.start()
        try:
            await sitl.wait_ready(READY_TIMEOUT_S)
            os.sched_setaffinity(0, peer_cpus)
            result[placement] = {"us_per_frame": round(await _answer_frames(port, frames), 1)}
        finally:
            os.sched_setaffinity(0, own_cpus)
            await sitl.stop()
    return result


async def _answer_frames(port: int, frames: int) -> float:
    """Play a do-nothing autopilot for ``frames`` frames; wall µs per frame after a warm-up."""
    loop = asyncio.get_running_loop()
    done: asyncio.Future[float] = loop.create_future()
    count = 0
    started_s = 0.0
    warm_up = 100

    def on_message(msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        nonlocal count, started_s
        if msg.get_type() != "HIL_SENSOR":
            return
        count += 1
        if count == warm_up:
            started_s = time.perf_counter()
        if count == warm_up + frames:
            done.set_result((time.perf_counter() - started_s) / frames * 1e6)
            return
        link.mav.hil_actuator_controls_send(msg.time_usec, [0.0] * 16, 0, 1)

    link = await MavlinkUdp.open(LinkAddress("udpout", "127.0.0.1", port), 1, 1, on_message)
    try:
        link.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
        async with asyncio.timeout(60.0):
            return await done
    finally:
        link.close()


# --------------------------------------------------------------------------------------- 4. profile
def _py_spy() -> str | None:
    found = shutil.which("py-spy")
    beside = Path(sys.executable).parent / "py-spy"
    return found or (str(beside) if beside.exists() else None)


async def _profile(stack: Stack, run_dir: Path, duration_s: float) -> dict[str, Any]:
    """Sample each process with py-spy for ``duration_s`` once the mission is under way."""
    spy = _py_spy()
    if spy is None:
        return {"error": "py-spy not found"}
    gcs_log = run_dir / "gcs.log"
    deadline = time.monotonic() + FLIGHT_TIMEOUT_S
    while "uploaded and verified" not in (gcs_log.read_text(errors="replace") if gcs_log.exists() else ""):
        if time.monotonic() > deadline:
            return {"error": "the mission never started"}
        await asyncio.sleep(0.1)
    procs = []
    for component in stack.components:
        assert component.process is not None
        out = run_dir / f"profile-{component.name}.txt"
        proc = await asyncio.create_subprocess_exec(
            spy, "record", "--gil", "--nonblocking", "--rate", "250", "--duration", f"{duration_s:g}",
            "--full-filenames", "--format", "raw", "--output", str(out), "--pid", str(component.process.pid),
            stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.DEVNULL,
        )
        procs.append((component.name, proc, out))
    result: dict[str, Any] = {"seconds": duration_s, "mode": "py-spy --gil (Python holding the GIL)"}
    for name, proc, out in procs:
        await proc.wait()
        result[name] = summarise_profile(out) if out.exists() else {"error": "no samples"}
    return result


def summarise_profile(path: Path) -> dict[str, Any]:
    """Percent of a process's samples in each part of :data:`PROFILE_PARTS` (py-spy raw format)."""
    parts: collections.Counter[str] = collections.Counter()
    total = 0
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not count.isdigit():
            continue
        total += int(count)
        parts[_part_of(stack.split(";"))] += int(count)
    return {
        "samples": total,
        "percent": {part: round(100.0 * n / total, 1) for part, n in parts.most_common()} if total else {},
    }


def _part_of(frames: list[str]) -> str:
    for frame in reversed(frames):
        for part, fragments in PROFILE_PARTS:
            if any(fragment in frame for fragment in fragments):
                return part
    return "other (imports, numpy glue, ...)"


# ------------------------------------------------------------------------------------------ report
def _cpu_text(cpu: dict[str, Any] | None, names: tuple[str, ...]) -> str:
    """``sitl / autopilot / …`` CPU ms (user + system) per simulated second, ``-`` where unknown."""
    cpu = cpu or {}
    return " / ".join(
        f"{c['user_ms_per_sim_s'] + c['sys_ms_per_sim_s']:.0f}" if (c := cpu.get(n)) else "-" for n in names
    )


def _print_tables(result: dict[str, Any]) -> None:
    print(f"\nfull stack, lockstep, unthrottled ({result['cpus']} CPUs, load {result['load_avg_start']})")
    print(f"{'controller':<11}{'flight RTF':>11}{'whole RTF':>10}{'flight sim/wall s':>19}"
          f"{'whole sim/wall s':>18}   CPU ms per sim s: sitl / autopilot / gcs   other load (CPUs)")
    for f in result["flights"]:
        cpu_text = _cpu_text(f["cpu_per_sim_s"], ("sitl", "autopilot", "gcs"))
        print(f"{f['controller']:<11}{f['flight_rtf']:>11}{f['whole_run_rtf']:>10}"
              f"{f['flight_sim_s']:>9.1f}/{f['flight_wall_s']:<9.1f}"
              f"{f['whole_run_sim_s']:>8.1f}/{f['whole_run_wall_s']:<9.1f}   {cpu_text:<26}"
              f"{f['other_load_cpus']:>6}"
              f"{'' if f['exit_status'] == 0 else '   (exit ' + str(f['exit_status']) + ')'}")
    if result["no_gcs"]:
        print("\nplant + autopilot, no ground station (bare listener)")
        print(f"{'controller':<11}{'IMU/physics Hz':>15}{'ground RTF':>11}{'hover RTF':>10}"
              "   hover CPU ms per sim s: sitl / autopilot   other load (CPUs)")
        for r in result["no_gcs"]:
            cpu_text = _cpu_text(r["hover"]["cpu_per_sim_s"], ("sitl", "autopilot"))
            rates = f"{r['imu_rate_hz']:g}/{r['physics_rate_hz']:g}"
            ground, hover = r["ground"]["rtf"], r["hover"]["rtf"]
            other = r["hover"]["other_load_cpus"]
            print(f"{r['controller']:<11}{rates:>15}{ground:>11}{hover:>10}   {cpu_text:<22}{other:>6}")
    if result.get("handover"):
        h = result["handover"]
        print(f"\nhand-over: real plant + do-nothing autopilot, wall µs per frame ({h.get('frames')} frames)")
        for placement in ("one CPU", "two CPUs"):
            if placement in h:
                print(f"  {placement:<9} {h[placement]['us_per_frame']:8.1f}")
        if "error" in h:
            print(f"  {h['error']}")
    profile = next((f["profile"] for f in result["flights"] if "profile" in f), None)
    if profile is not None:
        mode, seconds = profile.get("mode", ""), profile.get("seconds")
        print(f"\nwhere the time goes: {mode}, {seconds} s of an MPC mission")
        for name in ("sitl", "autopilot", "gcs"):
            p = profile.get(name, {})
            shares = ", ".join(f"{part} {pct}%" for part, pct in p.get("percent", {}).items() if pct >= 1.0)
            print(f"  {name:<10} ({p.get('samples', 0)} samples): {shares or p.get('error', '')}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--controllers", default=",".join(COMPARISON),
        help=f"comma-separated flights to fly, of: {', '.join(controller_names())}",
    )
    p.add_argument("--repeat", type=int, default=1, help="flights per controller (the median is judged)")
    p.add_argument("--rates", default="250/1000,200/1000,250/500",
                   help="IMU/physics Hz pairs for the no-GCS measurement ('' skips it)")
    p.add_argument("--no-gcs-controller", default=DEFAULT_CONTROLLER, choices=controller_names(),
                   help="controller of the no-GCS hover")
    p.add_argument("--window-s", type=float, default=4.0, help="wall seconds per no-GCS window")
    p.add_argument("--handover-frames", type=int, default=2000, help="frames per hand-over run (0 skips)")
    p.add_argument("--profile-s", type=float, default=0.0, help="py-spy seconds of an extra MPC flight")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=OUT_PATH)
    opts = p.parse_args(argv)
    unknown = [c for c in opts.controllers.split(",") if c and c not in controller_names()]
    if unknown:
        p.error(f"--controllers: unknown {', '.join(unknown)} (known: {', '.join(controller_names())})")
    return opts


async def run(opts: argparse.Namespace, work_dir: Path) -> dict[str, Any]:
    """Every measurement in turn (one stack at a time: the machine has few cores)."""
    result: dict[str, Any] = {
        "benchmark": "stack",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_avg_start": [round(x, 2) for x in os.getloadavg()],
        "target_rtf": TARGET_RTF,
        "goal_rtf": GOAL_RTF,
        "flights": [],
        "no_gcs": [],
        "handover": None,
    }
    controllers = list(filter(None, opts.controllers.split(",")))
    for repeat in range(opts.repeat):
        for controller in controllers:
            run_dir = work_dir / f"fly-{controller}-{repeat}"
            result["flights"].append(await fly(controller, opts.seed, run_dir))
    for pair in filter(None, opts.rates.split(",")):
        imu_hz, physics_hz = (float(x) for x in pair.split("/"))
        run_dir = work_dir / f"no-gcs-{imu_hz:g}-{physics_hz:g}"
        result["no_gcs"].append(
            await no_gcs(opts.no_gcs_controller, opts.seed, imu_hz, physics_hz, opts.window_s, run_dir)
        )
    if opts.handover_frames > 0:
        result["handover"] = await handover(opts.handover_frames, work_dir)
    if opts.profile_s > 0:
        profiled = await fly("mpc", opts.seed, work_dir / "profile-mpc", opts.profile_s)
        result["flights"].append({**profiled, "controller": "mpc (profiled)"})
    result["median_flight_rtf"] = {
        c: statistics.median(f["flight_rtf"] or 0.0 for f in result["flights"] if f["controller"] == c)
        for c in controllers
    }
    result["meets_target"] = bool(controllers) and all(
        f["exit_status"] == 0 for f in result["flights"]
    ) and all(rtf >= TARGET_RTF for rtf in result["median_flight_rtf"].values())
    result["load_avg_end"] = [round(x, 2) for x in os.getloadavg()]
    return result


def main(argv: list[str] | None = None) -> None:
    """Run, print, write ``bench/out/stack.json``."""
    opts = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-stack-") as tmp:
        result = asyncio.run(run(opts, Path(tmp)))
    _print_tables(result)
    verdict = "meets" if result["meets_target"] else "MISSES"
    medians = ", ".join(f"{c} {rtf:g}x" for c, rtf in result["median_flight_rtf"].items())
    print(f"\nmedian flight RTF: {medians or '-'}")
    print(f"target: each controller's median flight >= {TARGET_RTF:g}x real time -> {verdict} it "
          f"(goal {GOAL_RTF:g}x)")
    opts.out.parent.mkdir(parents=True, exist_ok=True)
    opts.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {opts.out}")


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):
        main()
