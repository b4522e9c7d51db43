"""``campaign``: fly every flight a spec names on a Dask cluster, and report on the results.

    campaign run SPEC.toml --out DIR [--scheduler tcp://HOST:PORT] [--workers N] [--retry-failed]
    campaign report DIR

Exit status: 0 done (a failed flight is a row, not an error), 1 the cluster or the folder failed, 2 a
bad flag or spec (before any flight), 130 interrupted (Ctrl-C; every row written is kept).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flightkit.cli import OneLineArgumentParser, fail

PROG = "campaign"
EXIT_FAILED, EXIT_INTERRUPTED = 1, 130


def _workers(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 1")
    return int(text)


def _scheduler(text: str) -> str:
    if "://" not in text or not text.split("://", 1)[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address such as tcp://HOST:PORT")
    return text


def build_parser() -> OneLineArgumentParser:
    """The command line."""
    parser = OneLineArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = commands.add_parser("run", help="fly every flight of a spec that has no row yet")
    run.add_argument("spec", type=Path, metavar="SPEC.toml")
    run.add_argument("--out", type=Path, required=True, help="campaign folder (results.parquet, runs/)")
    run.add_argument("--scheduler", type=_scheduler, help="a running Dask scheduler (default: local workers)")
    run.add_argument("--workers", type=_workers, help="worker processes of the local cluster (one per CPU)")
    run.add_argument("--retry-failed", action="store_true", help="fly failed and timed-out flights again")
    report = commands.add_parser("report", help="write DIR/report.md and its plots")
    report.add_argument("dir", type=Path, metavar="DIR")
    return parser


def _run(args: argparse.Namespace) -> int:
    from campaign import runner
    from campaign.flights import plan
    from campaign.spec import SpecError, load_spec

    try:
        spec = load_spec(args.spec)
        flights = plan(spec)
    except SpecError as exc:
        fail(PROG, f"{args.spec}: {exc}")
    if args.out.exists() and not args.out.is_dir():
        fail(PROG, f"--out {args.out}: not a folder")
    shape = (f"{len(spec.conditions)} conditions × {len(spec.seeds)} seeds × "
             f"{len(spec.controllers)} controllers")
    print(f"{PROG}: {spec.name}: {len(flights)} flights ({shape}) into {args.out}", flush=True)
    try:
        with runner.connect(args.scheduler, args.workers) as client:
            workers = len(client.scheduler_info().get("workers", {}))
            where = args.scheduler or "a local cluster"
            dashboard = runner.dashboard_link(client)
            print(f"{PROG}: {workers} workers on {where}" + (f", dashboard {dashboard}" if dashboard else ""),
                  flush=True)
            summary = runner.run(client, spec, flights, args.out, args.retry_failed, args.spec)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted: every stack stopped, the rows written are kept in {args.out}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    rate = f", {summary.flights_per_min:.1f} flights/min" if summary.flights_per_min else ""
    print(f"{PROG}: {summary.flown} flown ({summary.failed} not ok), {summary.kept} already had a row, in "
          f"{summary.wall_s:.0f} s{rate}; results: {args.out / 'results.parquet'}", flush=True)
    return 0


def _report(args: argparse.Namespace) -> int:
    from campaign.report import ReportError, write_report

    try:
        path = write_report(args.dir)
    except ReportError as exc:
        fail(PROG, str(exc), status=EXIT_FAILED)
    print(f"{PROG}: report: {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``campaign``."""
    args = build_parser().parse_args(argv)
    return _run(args) if args.command == "run" else _report(args)


if __name__ == "__main__":
    sys.exit(main())
