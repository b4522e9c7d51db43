"""A run of the stack: plant and autopilot on leased loopback ports, a ground station against them.

    async with Stack(run_dir, controller="mpc", seed=0) as stack:
        code = await stack.run_gcs(["fly-square", "--out", str(run_dir)])

or, with the ground station listening before the vehicle's clock starts (``gcs fly-*`` commands,
which log the readiness line once their link is open):

    async with Stack(run_dir, controller="mpc", seed=0, gcs_args=["fly-square", ...]) as stack:
        code = await stack.wait_gcs()

Leaving the block (normally, on an exception, on cancellation by Ctrl-C) stops every process; a
component that exits while the ground station runs stops the run with :class:`ComponentError`.

Many stacks may run on one host at once: each leases its ports (:mod:`launcher.ports`) and a CPU for
its lockstep pair (:mod:`launcher.cpus`; ``pin_lockstep``), the ground station on the other CPUs.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from types import TracebackType

from flightkit.controllers import DEFAULT_CONTROLLER
from launcher.cpus import cpu_split, lease_pair_cpu
from launcher.leases import Lease
from launcher.ports import lease_udp_ports
from launcher.process import Component, ComponentError

log = logging.getLogger("launcher")

READY_TIMEOUT_S = 60.0


class Stack:
    """The plant and the autopilot of one run, with the ports they use (leased until :meth:`stop`).

    ``gcs_args``, if given, is a ground-station command started after the plant and before the
    autopilot, once it listens (:meth:`wait_gcs`): its setup then ends at the same vehicle time
    however long it took to start, which a short ``--start-at`` needs.
    """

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
        gcs_args: list[str] | None = None,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.state_dir = self.run_dir / "autopilot-state"
        """The autopilot's ``--state-dir`` (parameters stored here before the start are its own)."""
        self.controller = controller
        self.seed = seed
        self.speed = speed
        self.sitl_args = list(sitl_args or [])
        self.autopilot_args = list(autopilot_args or [])
        self.echo_gcs = echo_gcs
        self.pin_lockstep = pin_lockstep
        self.gcs_args = list(gcs_args) if gcs_args is not None else None
        self.lockstep_cpus: frozenset[int] | None = None
        self.other_cpus: frozenset[int] | None = None
        ports, leases = lease_udp_ports(3)
        self.sim_port, self.gcs_port, self.api_port = ports
        self._leases: list[Lease] = leases
        self.components: list[Component] = []

    @property
    def gcs_url(self) -> str:
        """Where a ground station listens for this run's autopilot."""
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def api_url(self) -> str:
        """Where an API client (MAVSDK) listens for this run's autopilot."""
        return f"udpin:127.0.0.1:{self.api_port}"

    def _place(self) -> None:
        """Lease a CPU for the lockstep pair (if pinning and one is free); the rest go elsewhere."""
        leased = lease_pair_cpu() if self.pin_lockstep else None
        if leased is None:
            return
        cpu, lease = leased
        self._leases.append(lease)
        split = cpu_split(cpu)
        if split is not None:
            self.lockstep_cpus, self.other_cpus = split

    async def __aenter__(self) -> Stack:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        try:
            self._place()
            sitl = Component(
                "sitl",
                "sitl",
                ["--listen", f"127.0.0.1:{self.sim_port}", "--speed", str(self.speed),
                 "--seed", str(self.seed), *self.sitl_args],
                self.run_dir / "sitl.log",
                cpus=self.lockstep_cpus,
            )
            first = [sitl] if self.gcs_args is None else [sitl, self._gcs(self.gcs_args)]
            await asyncio.gather(*(self._start(c) for c in first))
            await self._start(Component(
                "autopilot",
                "autopilot",
                ["--sim", f"127.0.0.1:{self.sim_port}", "--controller", self.controller,
                 "--gcs", f"udpout:127.0.0.1:{self.gcs_port}", "--api", f"udpout:127.0.0.1:{self.api_port}",
                 "--state-dir", str(self.state_dir), *self.autopilot_args],
                self.run_dir / "autopilot.log",
                cpus=self.lockstep_cpus,
            ))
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

    def _gcs(self, args: list[str]) -> Component:
        """``gcs ARGS --connect <this run>``, logged to gcs.log."""
        return Component(
            "gcs", "gcs", [*args, "--connect", self.gcs_url], self.run_dir / "gcs.log", self.echo_gcs,
            cpus=self.other_cpus,
        )

    async def run_gcs(self, args: list[str]) -> int:
        """Run ``gcs ARGS --connect <this run>`` to its end; its exit code.

        Raises :class:`ComponentError` if the plant or the autopilot exits first.
        """
        gcs = self._gcs(args)
        self.components.append(gcs)
        await gcs.start()
        return await self.watch(asyncio.ensure_future(gcs.wait()))

    async def wait_gcs(self) -> int:
        """Wait for the ground station of ``gcs_args`` to end; its exit code (as :meth:`run_gcs`)."""
        (gcs,) = (c for c in self.components if c.name == "gcs")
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
        """Stop every component, the ground station first; then give the ports and the CPU back.

        A cancellation meanwhile (a timeout, a second Ctrl-C) does not cut it short: every process is
        gone before the cancellation goes on.
        """
        cancelled = False
        for component in sorted(reversed(self.components), key=lambda c: c.name != "gcs"):
            while True:
                try:
                    await component.stop()
                    break
                except asyncio.CancelledError:
                    cancelled = True
        for lease in self._leases:
            lease.release()
        if cancelled:
            raise asyncio.CancelledError
