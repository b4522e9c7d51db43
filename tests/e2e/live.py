"""Helpers for tests against the running stack: outside programs that always stop, waiting on streams,
and the vehicle's true position from the relayed HIL_STATE_QUATERNION.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import signal
import socket
import time
from collections.abc import AsyncIterator, Callable, Sequence
from pathlib import Path
from typing import TypeVar

import numpy as np

from flightkit.frames import geodetic_to_ned
from flightkit.transport import mavlink
from tests.conftest import processes_mentioning

T = TypeVar("T")
PLANT_HOME = (47.397742, 8.545594, 488.0)
"""The plant's default ``--home`` (lat °, lon °, alt m AMSL): where the vehicle truly starts."""
SINCE_ARMING = frozenset({
    "armed_time_s", "takeoff_liftoff_time_s", "ekf_pos_rmse_m", "ekf_pos_horizontal_rmse_m",
    "ekf_pos_vertical_rmse_m", "ekf_att_rmse_deg",
    # the estimate's liftoff: its altitude at arming + 0.1 m
    "est_takeoff_rise_time_s", "est_takeoff_settling_time_2pct_s", "est_takeoff_settling_time_5pct_s",
})
"""summary.json metrics referenced to the instant of arming, which follows the ground station's wall-clock
timing."""
WALL_CLOCK = frozenset({"mpc_solve_p50_ms", "mpc_solve_p99_ms"})
"""summary.json metrics measured on the wall clock (they follow the machine's load)."""
UNSEEDED = SINCE_ARMING | WALL_CLOCK
"""The metrics one seed does not fix: all others are the same for the same seed."""


def free_tcp_port() -> int:
    """A loopback TCP port that is free right now (for mavsdk_server's gRPC)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``predicate`` until true; AssertionError naming ``what`` after ``timeout_s`` (wall)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def leftover_processes(run_dir: Path) -> list[int]:
    """Live processes of a run: those naming ``run_dir`` (autopilot, gcs) and the plant, found by the
    address its log says it listened on (its command line does not name the folder)."""
    pids = set(processes_mentioning(str(run_dir)))
    for sitl_log in run_dir.rglob("sitl.log"):
        if match := re.search(r"listening on (\S+) for", sitl_log.read_text(errors="replace")):
            pids.update(processes_mentioning(f"--listen {match.group(1)}"))
    return sorted(pids)


def truth_ned_m(msg: mavlink.MAVLink_hil_state_quaternion_message) -> np.ndarray:
    """The true position (NED m) around the plant's home, from a relayed HIL_STATE_QUATERNION."""
    return geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, *PLANT_HOME)


async def first(stream: AsyncIterator[T], accept: Callable[[T], bool], timeout_s: float, what: str) -> T:
    """The first value of ``stream`` that ``accept`` takes within ``timeout_s`` (wall); closes ``stream``."""
    try:
        async with contextlib.aclosing(stream), asyncio.timeout(timeout_s):  # type: ignore[type-var]
            async for value in stream:
                if accept(value):
                    return value
    except TimeoutError:
        raise AssertionError(f"no {what} within {timeout_s:g} s") from None
    raise AssertionError(f"the stream ended before {what}")


class ExternalProcess:
    """An outside program (mavsdk_server, MAVProxy) in its own session; its output is kept line by line
    in ``log_path`` and :attr:`lines`, and :meth:`stop` ends its whole process group.

        async with ExternalProcess([...], log_path) as proc:
            await proc.expect(r"Detected vehicle", 10)
    """

    def __init__(self, argv: Sequence[str], log_path: Path, cwd: Path | None = None) -> None:
        self.argv = list(argv)
        self.log_path = log_path
        self.cwd = cwd
        self.lines: list[str] = []
        self.process: asyncio.subprocess.Process | None = None
        self._cursor = 0
        self._new_line = asyncio.Event()
        self._pump: asyncio.Task[None] | None = None

    async def __aenter__(self) -> ExternalProcess:
        self.process = await asyncio.create_subprocess_exec(
            *self.argv, stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT, start_new_session=True, cwd=self.cwd,
        )
        self._pump = asyncio.create_task(self._copy_output())
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def _copy_output(self) -> None:
        assert self.process is not None and self.process.stdout is not None
        with open(self.log_path, "w") as log:
            while raw := await self.process.stdout.readline():
                line = raw.decode(errors="replace").rstrip()
                log.write(line + "\n")
                log.flush()
                self.lines.append(line)
                self._new_line.set()

    async def send(self, line: str) -> None:
        """Type one line on the program's standard input."""
        assert self.process is not None and self.process.stdin is not None
        self.process.stdin.write(line.encode() + b"\n")
        await self.process.stdin.drain()

    async def expect(self, pattern: str, timeout_s: float) -> re.Match[str]:
        """The next output line (after the last one expected) matching ``pattern``, within ``timeout_s``."""
        regex = re.compile(pattern)
        try:
            async with asyncio.timeout(timeout_s):
                while True:
                    for index in range(self._cursor, len(self.lines)):
                        if match := regex.search(self.lines[index]):
                            self._cursor = index + 1
                            return match
                    if self._pump is not None and self._pump.done():
                        break
                    self._new_line.clear()
                    await self._new_line.wait()
        except TimeoutError:
            pass
        tail = "\n".join(self.lines[-15:])
        raise AssertionError(f"{self.argv[0]}: no line matching {pattern!r} within {timeout_s:g} s:\n{tail}")

    async def stop(self) -> None:
        """SIGTERM, then SIGKILL, the program's process group; wait until it is gone."""
        if self.process is None:
            return
        for sig in (signal.SIGTERM, signal.SIGKILL):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, sig)
            try:
                async with asyncio.timeout(5.0):
                    await self.process.wait()
                break
            except TimeoutError:
                continue
        with contextlib.suppress(ProcessLookupError):  # anything it left in its group
            os.killpg(self.process.pid, signal.SIGKILL)
        if self._pump is not None:
            await asyncio.wait({self._pump}, timeout=2.0)


def udp_ports_of(pid: int) -> set[int]:
    """The local UDP ports the sockets of process ``pid`` are bound to (from /proc: its socket inodes
    matched against /proc/net/udp)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            target = os.readlink(fd)
            if target.startswith("socket:["):
                inodes.add(target[len("socket:[") : -1])
    ports = set()
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            ports.add(int(fields[1].split(":")[1], 16))
    return ports


def rss_bytes(pid: int) -> int:
    """Resident memory of process ``pid`` (VmRSS), bytes."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmRSS for process {pid}")
