"""``autopilot``: EKF + MPC/PID at a fixed rate on simulated time, speaking MAVLink to ground stations.

    autopilot --sim 127.0.0.1:4560 --controller NAME --gcs udpout:127.0.0.1:14550
              --api udpout:127.0.0.1:14540 --sysid 1 --state-dir DIR [--signing-key-file FILE]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flightkit import runtime
from flightkit.addresses import AddressError, LinkAddress, parse_host_port, parse_link
from flightkit.cli import OneLineArgumentParser, fail, setup_logging
from flightkit.controllers import DEFAULT_CONTROLLER, controller_names
from flightkit.param_file import ParamFileError, read_param_file
from flightkit.signing import SigningKeyError, is_no_key, read_key_file


def _sim_address(text: str) -> LinkAddress:
    try:
        host, port = parse_host_port(text.removeprefix("udpout:"))
    except AddressError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return LinkAddress("udpout", host, port)


def _out_link(text: str) -> LinkAddress:
    try:
        return parse_link(text, default_mode="udpout")
    except AddressError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _sysid(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 254:
        raise argparse.ArgumentTypeError(f"system id {text!r} must be 1-254")
    return int(text)


def _signing_key(text: str) -> bytes:
    try:
        key = read_key_file(Path(text))
    except SigningKeyError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if is_no_key(key):
        raise argparse.ArgumentTypeError(f"signing key file {text}: the all-zero key means no key")
    return key


def build_parser() -> OneLineArgumentParser:
    """The command line of ``autopilot``."""
    p = OneLineArgumentParser(prog="autopilot", description=__doc__.splitlines()[0])
    p.add_argument("--sim", type=_sim_address, default=_sim_address("127.0.0.1:4560"),
                   help="the plant's HIL address HOST:PORT (default 127.0.0.1:4560)")
    p.add_argument("--controller", choices=controller_names(), default=DEFAULT_CONTROLLER,
                   help=f"flight controller at start (sets CTRL_TYPE; default {DEFAULT_CONTROLLER})")
    p.add_argument("--gcs", type=_out_link, action="append", default=None,
                   help="ground-station link (repeatable; default udpout:127.0.0.1:14550)")
    p.add_argument("--api", type=_out_link, action="append", default=None,
                   help="API link, e.g. for MAVSDK (repeatable; default udpout:127.0.0.1:14540)")
    p.add_argument("--sysid", type=_sysid, default=1, help="MAVLink system id (default 1)")
    p.add_argument("--state-dir", type=Path, default=Path("autopilot-state"),
                   help="where parameters, the mission and the signing key persist "
                   "(default ./autopilot-state)")
    p.add_argument("--signing-key-file", dest="signing_key", type=_signing_key, metavar="FILE",
                   help="MAVLink 2 signing key, 64 hex digits (default: the key in --state-dir, if any)")
    p.add_argument("--params", type=Path, metavar="FILE",
                   help="set these parameters at start (QGroundControl .params or MAVProxy NAME VALUE lines; "
                   "over the stored values, saved like a parameter set; --controller wins over CTRL_TYPE)")
    p.add_argument("--verbose", action="store_true", help="debug logging")
    return p


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``autopilot``."""
    opts = build_parser().parse_args(argv)
    opts.gcs = opts.gcs or [_out_link("udpout:127.0.0.1:14550")]
    opts.api = opts.api or [_out_link("udpout:127.0.0.1:14540")]
    try:
        opts.param_values = read_param_file(opts.params) if opts.params is not None else {}
    except ParamFileError as exc:
        fail("autopilot", str(exc))
    setup_logging("autopilot", opts.verbose)
    from autopilot.app import run  # the heavy imports only once the command line is good

    try:
        runtime.run(run(opts))
    except (AddressError, ParamFileError, SigningKeyError) as exc:
        fail("autopilot", str(exc))
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
