"""The ``gcs`` command line: argument parsing and dispatch; everything it does goes through :mod:`gcs.client`.

Every command that talks to a vehicle takes ``--signing-key-file FILE`` (64 hex digits: what it sends
is signed, and only HEARTBEAT and RADIO_STATUS are taken unsigned); ``gcs signing setup --key-file F``
gives the vehicle a key (all zeros: removes it).

Exit status: 0 done, 1 the operation failed (no vehicle, refused, timeout, link lost), 2 bad flags,
addresses or files, 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Awaitable, Callable, Sequence
from datetime import datetime
from pathlib import Path

from flightkit import runtime
from flightkit.addresses import AddressError, parse_link
from flightkit.cli import OneLineArgumentParser, fail, setup_logging
from flightkit.controllers import controller_names
from flightkit.signing import SigningKeyError, is_no_key, read_key_file
from flightkit.transport import mavlink
from gcs import actions
from gcs.client import DEFAULT_URL, GcsError, Vehicle
from gcs.client.modes import FlightMode
from gcs.client.params import PARAM_ID_BYTES
from gcs.client.statustext import joined_texts, severity_name
from gcs.flight import DEFAULT_START_AT_S, EXIT_INTERRUPTED
from gcs.fly_square import SquareOptions
from gcs.fly_square import fly_and_log as fly_square
from gcs.fly_step import StepOptions
from gcs.fly_step import fly_and_log as fly_step
from gcs.progress import Progress
from gcs.report import ReportError, write_report
from gcs.step_metrics import AXES
from gcs.wpl import WplError, read_wpl

PROG = "gcs"
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
FLY_COMMANDS = ("fly-square", "fly-step")


def link_string(text: str) -> str:
    """argparse type: a ``udpin:``/``udpout:`` link string (a bare HOST:PORT means udpin)."""
    try:
        return str(parse_link(text, default_mode="udpin"))
    except AddressError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def key_file(text: str) -> bytes:
    """argparse type: a file holding a signing key (64 hex digits; all zeros allowed)."""
    try:
        return read_key_file(Path(text))
    except SigningKeyError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def signing_key_file(text: str) -> bytes:
    """argparse type: a file holding the signing key to sign with (not the all-zero "no key")."""
    key = key_file(text)
    if is_no_key(key):
        raise argparse.ArgumentTypeError(f"signing key file {text}: the all-zero key means no key")
    return key


def finite(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def non_negative_int(text: str) -> int:
    """argparse type: a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def non_zero(text: str) -> float:
    """argparse type: a finite number other than 0."""
    value = finite(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be 0")
    return value


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    value = non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def param_name(text: str) -> str:
    """argparse type: a parameter name of at most PARAM_ID_BYTES (MAVLink's param_id)."""
    if len(text.encode()) > PARAM_ID_BYTES:
        raise argparse.ArgumentTypeError(f"{text!r} is longer than MAVLink's {PARAM_ID_BYTES} characters")
    return text


def flight_mode(text: str) -> FlightMode:
    """argparse type: a PX4 flight mode name (``POSCTL``, ``AUTO.MISSION``; any case)."""
    try:
        return FlightMode.from_name(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _flight_options(fly: argparse.ArgumentParser) -> None:
    """The options every fly-* command has."""
    fly.add_argument("--controller", choices=controller_names(), help="set CTRL_TYPE first (default: keep)")
    fly.add_argument("--out", type=Path, help="output folder (runs/<time>)")
    fly.add_argument("--timeout", type=positive, default=300.0, help="wall-clock limit of the flight, s")
    fly.add_argument("--seed", type=int, help="the plant's seed, recorded in summary.json")
    fly.add_argument(
        "--start-at", type=non_negative_int, default=DEFAULT_START_AT_S,
        help=f"climb at this vehicle time, whole s since its boot ({DEFAULT_START_AT_S}; one seed is then "
        "one flight); 0 = as soon as ready",
    )
    fly.add_argument("--no-plots", action="store_true", help="no PNG figures (logs and summary.json only)")


def build_parser() -> OneLineArgumentParser:
    """The parser of every sub-command."""
    parser = OneLineArgumentParser(prog=PROG, description="Ground station for the MAVLink SITL quadrotor.")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging on stderr")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(
        name: str, help_text: str, connects: bool = True, within: argparse._SubParsersAction | None = None
    ) -> OneLineArgumentParser:
        """A sub-command; ``within`` an action group (``mission``, ``param``), whose own --connect and
        --wait hold the defaults, so the options may come before or after the action."""
        sub = (within or commands).add_parser(name, help=help_text, description=help_text)
        if connects:
            connect, wait, key = (argparse.SUPPRESS,) * 3 if within else (DEFAULT_URL, 10.0, None)
            sub.add_argument("--connect", type=link_string, default=connect, help=f"link ({DEFAULT_URL})")
            sub.add_argument("--wait", type=positive, default=wait, help="wait for the vehicle, s (10)")
            signing_option(sub, key)
        return sub

    def signing_option(sub: argparse.ArgumentParser, default: object = None) -> None:
        sub.add_argument(
            "--signing-key-file", dest="signing_key", type=signing_key_file, default=default, metavar="FILE",
            help="sign with the MAVLink 2 key in FILE (64 hex digits)",
        )

    fly = command("fly-square", "fly the square mission, log it and compute its metrics", connects=False)
    fly.add_argument("--connect", type=link_string, default=DEFAULT_URL, help=f"link ({DEFAULT_URL})")
    signing_option(fly)
    fly.add_argument("--side", type=positive, default=10.0, help="side of the square, m (10)")
    fly.add_argument("--alt", type=positive, default=5.0, help="altitude above home, m (5)")
    fly.add_argument("--speed", type=positive, default=2.0, help="ground speed on the legs, m/s (2)")
    fly.add_argument(
        "--acc", type=positive,
        help="the reference's horizontal acceleration limit, m/s^2: sets MPC_ACC_HOR first (default: keep)",
    )
    fly.add_argument(
        "--jerk", type=positive,
        help="the reference's horizontal jerk limit, m/s^3: sets MPC_JERK_AUTO first (default: keep)",
    )
    _flight_options(fly)

    step = command(
        "fly-step", "take off, hover, step the setpoint along one axis, hold, land; the step response",
        connects=False,
    )
    step.add_argument("--connect", type=link_string, default=DEFAULT_URL, help=f"link ({DEFAULT_URL})")
    signing_option(step)
    step.add_argument("--axis", choices=AXES, default="north", help="the stepped axis (north)")
    step.add_argument(
        "--size", type=non_zero, default=2.0, help="the step, m or degrees for yaw (2; NED: down + is lower)"
    )
    step.add_argument("--alt", type=positive, default=5.0, help="hover altitude above home, m (5)")
    step.add_argument(
        "--hover", type=positive_int, default=8, help="from the climb's start to the step, whole s (8)"
    )
    step.add_argument(
        "--hold", type=positive_int, default=8, help="from the step to the landing, whole s (8)"
    )
    _flight_options(step)

    status = command("status", "show the vehicle's state")
    status.add_argument("--watch", action="store_true", help="keep one line updated until Ctrl-C")

    mission = command("mission", "mission upload / download FILE (QGC WPL 110), clear, start")
    mission_actions = mission.add_subparsers(dest="action", required=True, metavar="ACTION")
    for action, text in (("upload", "upload a QGC WPL 110 file"), ("download", "save the mission as one")):
        command(action, text, within=mission_actions).add_argument("file", type=Path, metavar="FILE")
    command("clear", "clear the vehicle's mission", within=mission_actions)
    command("start", "start the mission from its first item (arms first)", within=mission_actions)

    param = command("param", "parameters: list, get NAME, set NAME VALUE")
    param_actions = param.add_subparsers(dest="action", required=True, metavar="ACTION")
    command("list", "every parameter", within=param_actions)
    getter = command("get", "one parameter", within=param_actions)
    getter.add_argument("name", type=param_name, metavar="NAME")
    setter = command("set", "set a parameter and show the value the vehicle echoes", within=param_actions)
    setter.add_argument("name", type=param_name, metavar="NAME")
    setter.add_argument("value", type=finite, metavar="VALUE")

    command("arm", "arm (refused unless the pre-arm checks pass)")
    disarm = command("disarm", "disarm")
    disarm.add_argument("--force", action="store_true", help="also in flight")
    takeoff = command("takeoff", "take off where the vehicle is")
    takeoff.add_argument("--alt", type=positive, default=5.0, help="altitude above home, m (5)")
    command("land", "land where the vehicle is")
    command("rtl", "return to launch and land")
    mode = command("mode", "switch flight mode (PX4's names: POSCTL, AUTO.LOITER, AUTO.MISSION, ...)")
    mode.add_argument("name", type=flight_mode, metavar="MODE")

    signing = command("signing", "MAVLink 2 signing: setup --key-file F (64 hex digits; zeros remove it)")
    signing_actions = signing.add_subparsers(dest="action", required=True, metavar="ACTION")
    setup = command("setup", "give the vehicle the key in F (SETUP_SIGNING) and check it took it",
                    within=signing_actions)
    setup.add_argument("--key-file", dest="new_key", type=key_file, required=True, metavar="F",
                       help="the new key, 64 hex digits (all zeros: stop signing)")

    report = command("report", "compare runs of any controllers and the paper's claims", connects=False)
    report.add_argument("runs", type=Path, nargs="+", metavar="RUN_DIR")
    report.add_argument("--out", type=Path, required=True, help="folder for report.md and the plots")
    return parser


def _check_outputs(args: argparse.Namespace) -> None:
    """Make a fly-* command's output folder (``--out``) or check the file to download into, before any traffic
    (``report`` makes its folder once the runs have been read)."""
    if args.command in FLY_COMMANDS:
        args.out = args.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            fail(f"{PROG} {args.command}", f"argument --out: cannot make folder {args.out}: {exc.strerror}")
    elif args.command == "mission" and args.action == "download":
        target: Path = args.file
        folder = target.parent
        if target.is_dir() or not folder.is_dir() or not os.access(folder, os.W_OK):
            why = "is a folder" if target.is_dir() else f"folder {folder} missing or not writable"
            fail(f"{PROG} mission download", f"cannot write {target}: {why}")


def _everyday(args: argparse.Namespace) -> Callable[[Vehicle], Awaitable[None]]:
    """The action of a connecting command."""
    match args.command, getattr(args, "action", None):
        case "status", _:
            return lambda v: actions.status(v, args.watch)
        case "mission", "upload":
            items = read_wpl(args.file)  # a bad file fails before any traffic
            return lambda v: actions.mission_upload(v, items, args.file)
        case "mission", "download":
            return lambda v: actions.mission_download(v, args.file)
        case "mission", "clear":
            return actions.mission_clear
        case "mission", "start":
            return actions.mission_start
        case "param", "list":
            return actions.param_list
        case "param", "get":
            return lambda v: actions.param_get(v, args.name)
        case "param", "set":
            return lambda v: actions.param_set(v, args.name, args.value)
        case "arm", _:
            return actions.arm
        case "disarm", _:
            return lambda v: actions.disarm(v, args.force)
        case "takeoff", _:
            return lambda v: actions.takeoff(v, args.alt)
        case "land", _:
            return actions.land
        case "mode", _:
            return lambda v: actions.set_mode(v, args.name)
        case "signing", "setup":
            return lambda v: actions.signing_setup(v, args.new_key)
        case _:
            return actions.rtl


async def _run_connected(args: argparse.Namespace, action: Callable[[Vehicle], Awaitable[None]]) -> None:
    """Connect, run ``action``; after it succeeds, print the vehicle's warnings that came meanwhile
    (e.g. a parameter taken but not saved): a failure already carries its reason."""
    texts: list[mavlink.MAVLink_message] = []

    def keep_text(msg: mavlink.MAVLink_message) -> None:
        if msg.get_type() == "STATUSTEXT":
            texts.append(msg)

    vehicle = await Vehicle.open(args.connect, [keep_text], signing_key=args.signing_key)
    try:
        await vehicle.wait_heartbeat(args.wait)
        await action(vehicle)
    finally:
        await vehicle.close()
    for severity, text in joined_texts(texts):
        if severity <= mavlink.MAV_SEVERITY_WARNING:
            print(f"vehicle {severity_name(severity)}: {text}", file=sys.stderr)


def _fly(args: argparse.Namespace) -> int:
    """Run a fly-* command; its exit status."""
    common = {
        "controller": args.controller, "out_dir": args.out, "timeout_s": args.timeout, "seed": args.seed,
        "start_at_s": args.start_at, "plots": not args.no_plots, "signing_key": args.signing_key,
    }
    if args.command == "fly-square":
        square = SquareOptions(args.connect, args.side, args.alt, args.speed, **common,
                               acc_mps2=args.acc, jerk_mps3=args.jerk)
        outcome = runtime.run(fly_square(square, Progress()))
    else:
        step = StepOptions(args.connect, args.axis, args.size, args.alt, args.hover, args.hold, **common)
        outcome = runtime.run(fly_step(step, Progress()))
    if outcome.status != EXIT_OK:
        print(f"{PROG} {args.command}: error: {outcome.message}", file=sys.stderr)
    return outcome.status


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``gcs`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _check_outputs(args)
    setup_logging(PROG, args.verbose)
    prog = f"{PROG} {args.command}"
    try:
        if args.command in FLY_COMMANDS:
            return _fly(args)
        if args.command == "report":
            print(f"wrote {write_report(args.runs, args.out)}")
            return EXIT_OK
        action = _everyday(args)
        runtime.run(_run_connected(args, action))
        return EXIT_OK
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_OK if getattr(args, "watch", False) else EXIT_INTERRUPTED
    except (AddressError, WplError, ReportError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except GcsError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
