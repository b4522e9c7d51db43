"""One child process of a run: started in its own session, logged to a file, stopped without orphans."""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import logging
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from flightkit.cli import READY_MARKER

log = logging.getLogger("launcher")

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child: get SIGTERM if the launcher dies, so a killed launcher leaves no orphan."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _child_setup(cpus: frozenset[int] | None) -> Callable[[], None]:
    """What the child runs before ``exec``: die with the launcher, and run only on ``cpus`` if given."""

    def setup() -> None:
        _die_with_parent()
        if cpus:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, cpus)

    return setup


class ComponentError(RuntimeError):
    """A component failed to start or stopped while the run needed it."""


class Component:
    """A child process (``python -m <module> args``) whose stdout and stderr go to ``log_path``.

    ``cpus``, if given, are the only CPUs it (and every thread it starts) may run on.
    """

    def __init__(
        self,
        name: str,
        module: str,
        args: list[str],
        log_path: Path,
        echo: bool = False,
        cpus: frozenset[int] | None = None,
    ) -> None:
        self.name = name
        self.argv = [sys.executable, "-m", module, *args]
        self.log_path = log_path
        self.echo = echo
        self.cpus = cpus
        self.process: asyncio.subprocess.Process | None = None
        self._pump: asyncio.Task[None] | None = None
        self._ready = asyncio.Event()

    async def start(self) -> None:
        """Start the process; its output is copied line by line into the log file."""
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log.info("starting %s: %s", self.name, " ".join(self.argv[2:]))
        self.process = await asyncio.create_subprocess_exec(
            *self.argv,
            stdin=asyncio.subprocess.DEVNULL,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=_child_setup(self.cpus),
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self._pump = asyncio.create_task(self._copy_output())

    async def _copy_output(self) -> None:
        assert self.process is not None and self.process.stdout is not None
        with open(self.log_path, "wb") as out:
            while line := await self.process.stdout.readline():
                out.write(line)
                out.flush()
                if READY_MARKER.encode() in line:
                    self._ready.set()
                if self.echo:
                    sys.stdout.buffer.write(line)
                    sys.stdout.flush()

    async def wait_ready(self, timeout_s: float) -> None:
        """Wait for the readiness line; raise :class:`ComponentError` if it exits or times out first."""
        assert self.process is not None
        ready = asyncio.create_task(self._ready.wait())
        exited = asyncio.create_task(self.process.wait())
        done, _ = await asyncio.wait({ready, exited}, timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED)
        for task in (ready, exited):
            if task not in done:
                task.cancel()
        if ready in done:
            return
        if exited in done:
            await self._drain()
            raise ComponentError(
                f"{self.name} exited with code {self.process.returncode} before it was ready: "
                f"{self.last_line()} (log: {self.log_path})"
            )
        raise ComponentError(f"{self.name} was not ready within {timeout_s:.0f} s (log: {self.log_path})")

    async def wait(self) -> int:
        """Wait for the process to exit; its exit code."""
        assert self.process is not None
        code = await self.process.wait()
        await self._drain()
        return code

    async def _drain(self) -> None:
        if self._pump is not None:
            await asyncio.wait({self._pump}, timeout=2.0)

    def last_line(self) -> str:
        """The last non-empty line of the log (what a failing component said last)."""
        try:
            lines = [ln for ln in self.log_path.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return "(no log)"
        return lines[-1].strip() if lines else "(no output)"

    @property
    def ready(self) -> bool:
        """True once the readiness line has come."""
        return self._ready.is_set()

    @property
    def running(self) -> bool:
        """True while the process has not exited."""
        return self.process is not None and self.process.returncode is None

    async def stop(self, grace_s: float = 5.0) -> None:
        """SIGINT, then SIGTERM, then SIGKILL the whole process group until it is gone."""
        if self.process is None:
            return
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
            if self.process.returncode is not None:
                break
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                async with asyncio.timeout(wait_s):
                    await self.process.wait()
            except TimeoutError:
                continue
        try:  # anything the child left in its group
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        await self._drain()
