"""``sitl``: the plant process (shared/CONTRACT.md). ``python -m sitl --help`` lists the flags."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import logging
import signal
from collections.abc import Callable, Sequence

from flightkit.addresses import AddressError, parse_host_port
from flightkit.airframe import load_airframe
from flightkit.cli import READY_MARKER, OneLineArgumentParser, fail, setup_logging
from flightkit.home import GeodeticPoint
from sitl.bridge import HilBridge
from sitl.plant import DEFAULT_HOME, Plant, PlantConfig, frame_timing
from sitl.sensors.gps import GpsConfig
from sitl.sensors.imu import ImuConfig
from sitl.wind import WindConfig

PROG = "sitl"


def _number(check: Callable[[float], bool], what: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not check(value):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what}")
        return value

    return parse


def _triple(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(v == v and abs(v) != float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers A,B,C")
    return values  # type: ignore[return-value]


def _home(text: str) -> GeodeticPoint:
    lat, lon, alt = _triple(text)
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude must be in (-90, 90), longitude in [-180, 180]")
    return GeodeticPoint(lat, lon, alt)


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative integer")
    return int(text)


def build_parser() -> OneLineArgumentParser:
    """The command line (one clear line and exit 2 on a bad flag or value)."""
    positive = _number(lambda v: v > 0.0 and v != float("inf"), "> 0")
    non_negative = _number(lambda v: 0.0 <= v < float("inf"), ">= 0")
    p = OneLineArgumentParser(prog=PROG, description="Quadrotor plant (physics, motors, sensors), HIL link.")
    home = DEFAULT_HOME
    add = p.add_argument
    add("--listen", default="127.0.0.1:4560", help="HOST:PORT for the autopilot (%(default)s)")
    add("--speed", type=non_negative, default=1.0, help="sim time / wall time; 0: unthrottled (%(default)g)")
    add("--seed", type=_seed, default=0, help="seed of every random stream: noise, gusts (%(default)d)")
    add("--home", type=_home, default=home,
        help=f"LAT,LON,ALT of home, deg, deg, m AMSL ({home.lat_deg},{home.lon_deg},{home.alt_m:g})")
    add("--wind", type=_triple, default=(0.0, 0.0, 0.0), help="mean wind N,E,D, m/s (0,0,0)")
    add("--mass-scale", type=positive, default=1.0, help="true mass / nominal mass (%(default)g)")
    add("--inertia-scale", type=positive, default=1.0, help="true inertia / nominal inertia (%(default)g)")
    add("--physics-rate-hz", type=positive, default=1000.0, help="physics step rate (%(default)g)")
    add("--imu-rate-hz", type=positive, default=ImuConfig.rate_hz, help="IMU (HIL_SENSOR) rate (%(default)g)")
    add("--gps-latency-ms", type=non_negative, default=0.0, help="GPS delivery latency (%(default)g)")
    add("--no-noise", action="store_true", help="turn every sensor noise, bias and gust off")
    add("--verbose", action="store_true", help="debug logging")
    return p


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The parsed command line (one clear line and exit 2 on a bad flag or value)."""
    return build_parser().parse_args(argv)


def build_config(args: argparse.Namespace) -> PlantConfig:
    """The plant configuration of parsed arguments; ValueError on inconsistent rates."""
    frame_timing(args.physics_rate_hz, args.imu_rate_hz)
    airframe = load_airframe().scaled(args.mass_scale, args.inertia_scale)
    config = PlantConfig(
        airframe=airframe,
        home=args.home,
        wind=WindConfig(mean_ned_mps=args.wind),
        seed=args.seed,
        physics_rate_hz=args.physics_rate_hz,
        imu=dataclasses.replace(ImuConfig(), rate_hz=args.imu_rate_hz),
        gps=GpsConfig(latency_ms=args.gps_latency_ms),
    )
    return config.noiseless() if args.no_noise else config


async def serve(args: argparse.Namespace, config: PlantConfig, log: logging.Logger) -> None:
    """Bind, announce readiness, run the lockstep loop until SIGINT / SIGTERM, log the counters."""
    host, port = parse_host_port(args.listen)
    bridge = HilBridge(Plant(config), speed=args.speed)
    await bridge.open(host, port)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, bridge.stop)
    try:
        assert bridge.link is not None
        log.info("%s listening on %s:%d for the autopilot", READY_MARKER, host, bridge.link.local_port)
        a = config.airframe
        log.info(
            "seed %d, speed %g, home %.7f,%.7f,%.1f m, wind %s m/s, mass %.3f kg, inertia scale %g, "
            "physics %g Hz, IMU %g Hz, GPS latency %g ms%s",
            config.seed, args.speed, config.home.lat_deg, config.home.lon_deg, config.home.alt_m,
            ",".join(f"{v:g}" for v in config.wind.mean_ned_mps), a.mass_kg, args.inertia_scale,
            config.physics_rate_hz, config.imu.rate_hz, config.gps.latency_ms,
            ", no noise" if args.no_noise else "",
        )
        await bridge.run()
    finally:
        bridge.close()
        log.info("stopped: %s", bridge.summary())


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point."""
    args = parse_args(argv)
    try:
        parse_host_port(args.listen)
        config = build_config(args)
    except (AddressError, ValueError) as exc:
        fail(PROG, str(exc))
    log = setup_logging(PROG, args.verbose)
    try:
        asyncio.run(serve(args, config, log))
    except AddressError as exc:
        fail(PROG, str(exc), status=1)


if __name__ == "__main__":
    main()
