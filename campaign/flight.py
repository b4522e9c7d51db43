"""One campaign flight on the worker that runs it: a whole stack through the launcher, then its row.

:func:`fly` is the plain function a campaign submits to Dask, one call per flight: small arguments in
(the :class:`~campaign.flights.Flight`, the campaign folder), one results row out. The run folder stays
where the worker wrote it (``DIR/runs/<condition>/<controller>/<seed>/``; on a cluster, ``DIR`` must
be a path every worker can write, shared or not). A flight that fails is a row with its reason, never
an exception; only a campaign stopped by the user (:func:`stop`) returns None.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import shutil
import socket
import time
from pathlib import Path
from typing import Any

from distributed import get_worker

from campaign.flights import STACK_SPEED, Flight
from campaign.results import flight_row
from launcher.params import store_params
from launcher.process import ComponentError
from launcher.stack import Stack

GCS_TIMEOUT_MARGIN_S = 30.0
"""The ground station's own ``--timeout`` is the flight's plus this: the campaign's limit acts first
and the flight is recorded as a ``timeout``."""
STOP_POLL_S = 0.2
_stopped: set[str] = set()
"""Campaigns stopped on this worker (by :func:`stop`); their flights end at once, without a row."""


def stop(campaign_id: str) -> None:
    """Stop every flight of ``campaign_id`` on this worker process (run by ``Client.run`` on Ctrl-C)."""
    _stopped.add(campaign_id)


def _worker_name() -> str:
    """The Dask worker's address, or host:pid outside one."""
    try:
        return str(get_worker().address)
    except ValueError:
        return f"{socket.gethostname()}:{os.getpid()}"


def _summary(run_dir: Path) -> dict[str, Any] | None:
    try:
        return json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None


async def _until_stopped(campaign_id: str) -> None:
    while campaign_id not in _stopped:
        await asyncio.sleep(STOP_POLL_S)


async def _fly_stack(flight: Flight, run_dir: Path) -> tuple[str, str]:
    """Fly within the flight's timeout: (status, reason) as far as the processes tell."""
    gcs_timeout_s = flight.timeout_s + GCS_TIMEOUT_MARGIN_S
    gcs_args = [*flight.mission_args, "--out", str(run_dir), "--timeout", f"{gcs_timeout_s:g}"]
    stack = Stack(
        run_dir, controller=flight.controller_type, seed=flight.seed, speed=STACK_SPEED,
        sitl_args=list(flight.sitl_args),
        autopilot_args=["--params", flight.params_file] if flight.params_file else [], gcs_args=gcs_args,
    )
    if flight.params:
        store_params(stack.state_dir, dict(flight.params))
    code, timed_out = 0, False
    async with contextlib.AsyncExitStack() as running:  # stops the stack outside the timeout
        try:
            async with asyncio.timeout(flight.timeout_s):
                await running.enter_async_context(stack)
                code = await stack.wait_gcs()
        except TimeoutError:
            timed_out = True
        except ComponentError as exc:
            return "failed", str(exc)
    if timed_out:
        gcs = next((c for c in stack.components if c.name == "gcs"), None)
        last = f"; the ground station said last: {gcs.last_line()}" if gcs is not None else ""
        return "timeout", f"not done within {flight.timeout_s:g} s (wall): every process stopped{last}"
    if code != 0:
        summary = _summary(run_dir)
        return "failed", summary["message"] if summary else f"gcs exited with code {code}, no summary"
    return "ok", ""


async def _fly_or_stop(flight: Flight, run_dir: Path, campaign_id: str) -> tuple[str, str] | None:
    flying = asyncio.ensure_future(_fly_stack(flight, run_dir))
    stopping = asyncio.ensure_future(_until_stopped(campaign_id))
    try:
        await asyncio.wait({flying, stopping}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        stopping.cancel()
        if not flying.done():
            flying.cancel()  # the stack's block stops every process on the way out
            with contextlib.suppress(asyncio.CancelledError):
                await flying
    return flying.result() if not flying.cancelled() else None


def late_start(summary: dict[str, Any] | None, seed: int) -> str | None:
    """Why a flight that landed is not its seed's flight (the start came after ``--start-at``), or None."""
    if not summary or not summary.get("start_at_s") or summary.get("start_acked_vehicle_time_s") is None:
        return None
    acked_s, start_at_s = summary["start_acked_vehicle_time_s"], summary["start_at_s"]
    if acked_s <= start_at_s:
        return None
    return (f"mission start acknowledged at vehicle time {acked_s:.2f} s, after --start-at {start_at_s:g} s: "
            f"not seed {seed}'s flight")


def fly(flight: Flight, out_dir: str, campaign_id: str) -> dict[str, Any] | None:
    """Fly ``flight`` into ``out_dir``/runs/...; its results row (None if the campaign was stopped)."""
    run_dir = Path(out_dir) / "runs" / flight.run_path
    shutil.rmtree(run_dir, ignore_errors=True)  # nothing of an earlier attempt (its parameters) stays
    started_s = time.monotonic()
    try:
        outcome = asyncio.run(_fly_or_stop(flight, run_dir, campaign_id))
    except (OSError, ValueError) as exc:  # the run folder or its parameters could not be written
        outcome = ("failed", f"cannot prepare {run_dir}: {exc}")
    if outcome is None:
        return None
    status, reason = outcome
    summary = _summary(run_dir)
    if status == "ok" and (late := late_start(summary, flight.seed)) is not None:
        status, reason = "failed", late
    return flight_row(flight, status, reason, time.monotonic() - started_s, _worker_name(), summary,
                      str(flight.run_path))
