"""``flystack``: fly the square with the real processes on loopback and keep the run's files.

    flystack fly [--controller NAME|both|all] [--seed N] [--out DIR] [-- extra gcs fly-square flags]

NAME is a registered controller (:mod:`flightkit.controllers`). ``both`` flies MPC then PID, ``all``
every registered controller, each with the same seed into ``DIR/<name>/``, then one ``gcs report``
over the runs.
"""

from __future__ import annotations

import asyncio
import logging
import sys
import time
from pathlib import Path

from flightkit.cli import OneLineArgumentParser, setup_logging
from flightkit.controllers import COMPARISON, DEFAULT_CONTROLLER, controller_names
from launcher.process import ComponentError
from launcher.stack import Stack

log = logging.getLogger("launcher")

GROUPS = {"both": COMPARISON, "all": controller_names()}
"""``--controller`` values that fly several controllers, in the order flown."""


async def fly_one(run_dir: Path, controller: str, seed: int, args: list[str], sitl_args: list[str]) -> int:
    """Fly the square once with ``controller``; the ground station's exit code. The station listens
    before the autopilot starts, so it hears the first heartbeat: the vehicle's clock runs many times
    faster than the wall clock on the ground, and a station that waits for a later one may start the
    mission after ``--start-at`` (then not the seed's flight)."""
    gcs_args = ["fly-square", "--controller", controller, "--seed", str(seed), "--out", str(run_dir), *args]
    async with Stack(
        run_dir, controller=controller, seed=seed, sitl_args=sitl_args, echo_gcs=True, gcs_args=gcs_args
    ) as stack:
        return await stack.wait_gcs()


async def report(run_dirs: list[Path], out_dir: Path) -> int:
    """Run ``gcs report`` over finished runs; its exit code."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs", "report", *map(str, run_dirs), "--out", str(out_dir)
    )
    return await proc.wait()


async def fly(controller: str, seed: int, out_dir: Path, args: list[str], sitl_args: list[str]) -> int:
    """Fly one controller or a group (:data:`GROUPS`) and, for a group, write the comparison report."""
    controllers = list(GROUPS.get(controller, (controller,)))
    runs = {c: out_dir / c if len(controllers) > 1 else out_dir for c in controllers}
    for name, run_dir in runs.items():
        code = await fly_one(run_dir, name, seed, args, sitl_args)
        print(f"flystack: {name} run in {run_dir} finished with exit code {code}", flush=True)
        if code != 0:
            return code
    if len(runs) > 1:
        code = await report(list(runs.values()), out_dir)
        if code != 0:
            return code
        print(f"flystack: report: {out_dir / 'report.md'}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``flystack``."""
    parser = OneLineArgumentParser(prog="flystack", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    fly_p = sub.add_parser("fly", help="fly the square mission")
    fly_p.add_argument(
        "--controller", choices=[*controller_names(), *GROUPS], default=DEFAULT_CONTROLLER,
        help=f"a controller, both (MPC then PID) or all (every controller); default {DEFAULT_CONTROLLER}",
    )
    fly_p.add_argument("--seed", type=int, default=0)
    fly_p.add_argument("--out", type=Path, default=None, help="run folder (default runs/<time>)")
    fly_p.add_argument("--sitl-arg", action="append", default=[], help="extra sitl flag (repeatable)")
    fly_p.add_argument("gcs_args", nargs="*", help="extra gcs fly-square flags (after --)")
    opts = parser.parse_args(argv)
    setup_logging("launcher")
    out_dir = opts.out or Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    try:
        code = asyncio.run(fly(opts.controller, opts.seed, out_dir, opts.gcs_args, opts.sitl_arg))
    except ComponentError as exc:
        print(f"flystack: error: {exc}", file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        print("flystack: interrupted; every process stopped", file=sys.stderr)
        code = 130
    print(f"flystack: run folder: {out_dir}", flush=True)
    raise SystemExit(code)


if __name__ == "__main__":
    main()
