"""Altitude hold against the ground, measured from outside the project's ground station.

For each seed, two flights of the MPC square (10 m side, 5 m up, 2 m/s) on a fresh sitl + autopilot
(:class:`launcher.stack.Stack`, as ``flystack`` starts them):

1. **Outside**: a plain pymavlink client on the GCS link flies it by itself: waits for home and the
   pre-arm checks, sets CTRL_TYPE (MPC) and MIS_LAUNCH_GRID 1 s, uploads the seven items with
   MISSION_ITEM_INT (its own flat-earth corners around HOME_POSITION), arms at vehicle time 18.5 s
   and sends MISSION_START at 19.1 s (the climb starts at 20 s, as ``gcs fly-square`` does it).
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
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pymavlink import mavutil

from launcher.stack import Stack

SIDE_M, ALT_M, SPEED_MPS = 10.0, 5.0, 2.0
ARM_AT_S, START_AT_S = 18.5, 19.1  # vehicle time: the launch grid (1 s) then climbs at 20 s
CORNER_EXCLUSION_M = 1.5
LEG_ITEMS = range(2, 6)  # the four corners: takeoff 0, speed 1, corners 2-5, land 6
RISE_FRACTION = 0.95
RMSE_MAX_M = 0.08
AGREEMENT_M = 0.01
FLIGHT_TIMEOUT_S = 600.0  # wall
EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius, for the client's own flat-earth corners
CTRL_TYPE_MPC = 1
OUT_DIR = Path(__file__).resolve().parent / "out" / "altitude"
_UPLOAD_REPLIES = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")


@dataclass
class Track:
    """What one pymavlink client heard: truth samples with the current item, and the takeoff point."""

    samples: list[tuple[float, float, float, int]] = field(default_factory=list)  # lat, lon, alt, item
    takeoff: tuple[float, float, float] | None = None
    truth: tuple[float, float, float] | None = None
    item: int = -1
    armed: bool = False
    flown: bool = False  # armed once, then disarmed

    def take(self, msg: mavutil.mavlink.MAVLink_message) -> None:
        kind = msg.get_type()
        if kind == "HIL_STATE_QUATERNION":
            self.truth = (msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
            if self.armed:
                self.samples.append((*self.truth, self.item))
        elif kind == "MISSION_CURRENT":
            self.item = msg.seq
        elif kind == "HEARTBEAT" and msg.get_srcSystem() == 1 and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
            armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed and not self.armed:
                self.takeoff = self.truth
            self.flown |= self.armed and not armed
            self.armed = armed


@dataclass(frozen=True)
class Measured:
    """Truth-only figures of one flight."""

    max_height_m: float
    reached_95pct: bool
    legs_rmse_m: float
    straight_rmse_m: float


def _ned(lat: float, lon: float, alt: float, ref: tuple[float, float, float]) -> tuple[float, float, float]:
    """Flat-earth NED metres of a point around ``ref`` (lat, lon deg, alt m)."""
    north = math.radians(lat - ref[0]) * EARTH_RADIUS_M
    east = math.radians(lon - ref[1]) * EARTH_RADIUS_M * math.cos(math.radians(ref[0]))
    return north, east, -(alt - ref[2])


def measure(track: Track) -> Measured:
    """Height above the true takeoff point, on the legs and the straight legs."""
    if track.takeoff is None:
        raise RuntimeError("never armed")
    corners = [(0.0, 0.0), (SIDE_M, 0.0), (SIDE_M, SIDE_M), (0.0, SIDE_M)]
    heights, legs, straight = [], [], []
    for lat, lon, alt, item in track.samples:
        north, east, down = _ned(lat, lon, alt, track.takeoff)
        heights.append(-down)
        if item in LEG_ITEMS:
            legs.append(-down - ALT_M)
            if all(math.hypot(north - n, east - e) > CORNER_EXCLUSION_M for n, e in corners):
                straight.append(-down - ALT_M)

    def rmse(errors: list[float]) -> float:
        return math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else math.nan

    top = max(heights) if heights else math.nan
    return Measured(top, top >= RISE_FRACTION * ALT_M, rmse(legs), rmse(straight))


def listen(url: str, track: Track, stop: threading.Event) -> None:
    """Record what a vehicle sends on ``url`` until ``stop`` (a passive pymavlink client)."""
    link = mavutil.mavlink_connection(url, source_system=250)
    try:
        while not stop.is_set():
            msg = link.recv_match(blocking=True, timeout=0.2)
            if msg is not None:
                track.take(msg)
    finally:
        link.close()


class OutsideClient:
    """A plain pymavlink ground station that flies the square on its own."""

    def __init__(self, url: str) -> None:
        self.link = mavutil.mavlink_connection(url, source_system=255)
        self.track = Track()
        self.vehicle_time_s = 0.0
        self.home: tuple[float, float, float] | None = None
        self.prearm_ok = False
        self._beat_s = -math.inf

    def recv(self, timeout_s: float = 0.5) -> mavutil.mavlink.MAVLink_message | None:
        """The next message (None after ``timeout_s``); a GCS HEARTBEAT every wall second meanwhile."""
        if time.monotonic() - self._beat_s >= 1.0:
            m = mavutil.mavlink
            self.link.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)
            self._beat_s = time.monotonic()
        msg = self.link.recv_match(blocking=True, timeout=timeout_s)
        if msg is None:
            return None
        self.track.take(msg)
        kind = msg.get_type()
        if kind in ("ATTITUDE", "LOCAL_POSITION_NED"):
            self.vehicle_time_s = msg.time_boot_ms * 1e-3
        elif kind == "HOME_POSITION":
            self.home = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        elif kind == "SYS_STATUS":
            health = msg.onboard_control_sensors_health
            self.prearm_ok = bool(health & mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        return msg

    def until(self, done: object, what: str, timeout_s: float = 120.0) -> mavutil.mavlink.MAVLink_message:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.recv()
            if msg is not None and done(msg):  # type: ignore[operator]
                return msg
        raise TimeoutError(f"no {what} within {timeout_s:g} s")

    def command(self, command: int, *params: float) -> None:
        padded = [*params, *([0.0] * (7 - len(params)))]
        self.link.mav.command_long_send(1, 1, command, 0, *padded)
        ack = self.until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, f"{command} ACK")
        if ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError(f"command {command} refused: result {ack.result}")

    def set_param(self, name: str, value: float) -> None:
        self.link.mav.param_set_send(1, 1, name.encode(), value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        self.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, f"PARAM_VALUE {name}")

    def upload(self, items: list[tuple[int, int, float, float, float, tuple[float, ...]]]) -> None:
        m = mavutil.mavlink
        self.link.mav.mission_count_send(1, 1, len(items), m.MAV_MISSION_TYPE_MISSION)
        while True:
            msg = self.until(lambda x: x.get_type() in _UPLOAD_REPLIES, "mission request")
            if msg.get_type() == "MISSION_ACK":
                if msg.type != m.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"mission refused: {msg.type}")
                return
            command, frame, lat, lon, alt, params = items[msg.seq]
            self.link.mav.mission_item_int_send(
                1, 1, msg.seq, frame, command, 0, 1, *params, round(lat * 1e7), round(lon * 1e7), alt,
                m.MAV_MISSION_TYPE_MISSION,
            )

    def square(self) -> list[tuple[int, int, float, float, float, tuple[float, ...]]]:
        m = mavutil.mavlink
        assert self.home is not None
        lat0, lon0, _ = self.home

        def at(north: float, east: float) -> tuple[float, float]:
            lat = lat0 + math.degrees(north / EARTH_RADIUS_M)
            return lat, lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))

        rel, none = m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0.0, 0.0, 0.0, 0.0)
        items = [(m.MAV_CMD_NAV_TAKEOFF, rel, *at(0, 0), ALT_M, none)]
        speed = (1.0, SPEED_MPS, -1.0, 0.0)
        items.append((m.MAV_CMD_DO_CHANGE_SPEED, m.MAV_FRAME_MISSION, 0.0, 0.0, 0.0, speed))
        for north, east in ((SIDE_M, 0.0), (SIDE_M, SIDE_M), (0.0, SIDE_M), (0.0, 0.0)):
            items.append((m.MAV_CMD_NAV_WAYPOINT, rel, *at(north, east), ALT_M, none))
        items.append((m.MAV_CMD_NAV_LAND, rel, *at(0, 0), 0.0, none))
        return items

    def fly(self) -> Track:
        m = mavutil.mavlink
        self.until(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1, "vehicle heartbeat")
        self.until(lambda x: self.home is not None and self.prearm_ok, "home and pre-arm checks")
        self.set_param("CTRL_TYPE", CTRL_TYPE_MPC)
        self.set_param("MIS_LAUNCH_GRID", 1.0)
        self.upload(self.square())
        self.until(lambda x: self.vehicle_time_s >= ARM_AT_S, f"vehicle time {ARM_AT_S} s")
        self.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        self.until(lambda x: self.vehicle_time_s >= START_AT_S, f"vehicle time {START_AT_S} s")
        self.command(m.MAV_CMD_MISSION_START, 0.0, 0.0)
        end = time.monotonic() + FLIGHT_TIMEOUT_S
        while not self.track.flown:
            if time.monotonic() > end:
                raise TimeoutError("the flight did not end")
            self.recv()
        return self.track


async def outside_flight(run_dir: Path, seed: int) -> Measured:
    """The outside client flies the square on a fresh stack."""
    async with Stack(run_dir, controller="mpc", seed=seed) as stack:
        client = OutsideClient(stack.gcs_url)
        try:
            track = await asyncio.to_thread(client.fly)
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
