"""A run of the stack: plant and autopilot on free loopback ports, a ground station against them.

    async with Stack(run_dir, controller="mpc", seed=0) as stack:
        code = await stack.run_gcs(["fly-square", "--out", str(run_dir)])

Leaving the block (normally, on an exception, on cancellation by Ctrl-C) stops every process; a
component that exits while the ground station runs stops the run with :class:`ComponentError`.

With more than one CPU the plant and the autopilot share one CPU and the ground station gets the
others (``pin_lockstep``). In lockstep the two take turns, so one CPU is all they can use, and on
one CPU each hand-over is a plain task switch; across two CPUs every hand-over wakes an idle CPU,
which on a virtual machine costs ~100 µs a time, more than the frame's work
(``bench/bench_stack.py``).
"""

from __future__ import annotations

import asyncio
import logging
import os
from pathlib import Path
from types import TracebackType

from flightkit.controllers import DEFAULT_CONTROLLER
from launcher.ports import free_udp_ports
from launcher.process import Component, ComponentError

log = logging.getLogger("launcher")

READY_TIMEOUT_S = 60.0


def cpu_split() -> tuple[frozenset[int], frozenset[int]] | None:
    """(the CPU of the lockstep pair, the CPUs of everything else) of this process's CPUs; None on
    one CPU or where affinity is not supported."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return None
    if len(cpus) < 2:
        return None
    return frozenset(cpus[-1:]), frozenset(cpus[:-1])


class Stack:
    """The plant and the autopilot of one run, with the ports they use."""

    def __init__(
        self,
        run_dir: Path,
        controller: str = DEFAULT_CONTROLLER,
        seed: int = 0,
        speed: float = 0.0,
        sitl_args: list[str] | None = None,
        autopilot_args: list[str] | None = None,
        echo_gcs: bool = False,
        pin_lockstep: bool = True,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.controller = controller
        self.seed = seed
        self.speed = speed
        self.sitl_args = list(sitl_args or [])
        self.autopilot_args = list(autopilot_args or [])
        self.echo_gcs = echo_gcs
        split = cpu_split() if pin_lockstep else None
        self.lockstep_cpus, self.other_cpus = split if split is not None else (None, None)
        self.sim_port, self.gcs_port, self.api_port = free_udp_ports(3)
        self.components: list[Component] = []

    @property
    def gcs_url(self) -> str:
        """Where a ground station listens for this run's autopilot."""
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def api_url(self) -> str:
        """Where an API client (MAVSDK) listens for this run's autopilot."""
        return f"udpin:127.0.0.1:{self.api_port}"

    async def __aenter__(self) -> Stack:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        try:
            sitl = Component(
                "sitl",
                "sitl",
                ["--listen", f"127.0.0.1:{self.sim_port}", "--speed", str(self.speed),
                 "--seed", str(self.seed), *self.sitl_args],
                self.run_dir / "sitl.log",
                cpus=self.lockstep_cpus,
            )
            await self._start(sitl)
            autopilot = Component(
                "autopilot",
                "autopilot",
                ["--sim", f"127.0.0.1:{self.sim_port}", "--controller", self.controller,
                 "--gcs", f"udpout:127.0.0.1:{self.gcs_port}", "--api", f"udpout:127.0.0.1:{self.api_port}",
                 "--state-dir", str(self.run_dir / "autopilot-state"), *self.autopilot_args],
                self.run_dir / "autopilot.log",
                cpus=self.lockstep_cpus,
            )
            await self._start(autopilot)
        except BaseException:
            await self.stop()
            raise
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.stop()

    async def _start(self, component: Component) -> None:
        self.components.append(component)
        await component.start()
        await component.wait_ready(READY_TIMEOUT_S)

    async def run_gcs(self, args: list[str]) -> int:
        """Run ``gcs ARGS --connect <this run>`` to its end; its exit code.

        Raises :class:`ComponentError` if the plant or the autopilot exits first.
        """
        gcs = Component(
            "gcs", "gcs", [*args, "--connect", self.gcs_url], self.run_dir / "gcs.log", self.echo_gcs,
            cpus=self.other_cpus,
        )
        self.components.append(gcs)
        await gcs.start()
        return await self.watch(asyncio.ensure_future(gcs.wait()))

    async def watch(self, main: asyncio.Future[int]) -> int:
        """Await ``main`` while watching the plant and autopilot; a crash of either stops it."""
        watched = {asyncio.ensure_future(c.wait()): c for c in self.components if c.name != "gcs"}
        try:
            done, _ = await asyncio.wait({main, *watched}, return_when=asyncio.FIRST_COMPLETED)
            if main in done:
                return main.result()
            crashed = watched[next(iter(done - {main}))]
            raise ComponentError(
                f"{crashed.name} exited with code {crashed.process.returncode} during the run: "  # type: ignore[union-attr]
                f"{crashed.last_line()} (log: {crashed.log_path})"
            )
        finally:
            for task in (main, *watched):
                task.cancel()

    async def stop(self) -> None:
        """Stop every component, the ground station first."""
        for component in reversed(self.components):
            await component.stop()
