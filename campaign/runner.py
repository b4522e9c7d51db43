"""Flies a campaign on Dask: one task per flight, each row kept as it lands.

The client is the one handle (:func:`connect`): a :class:`distributed.LocalCluster` of single-threaded
worker processes (one per CPU, or ``--workers N``) unless a scheduler address is given, the same code
after that. :func:`run` submits :func:`campaign.flight.fly` for every flight without a row,
takes the rows back through ``as_completed`` and writes each at once (:class:`~campaign.results.Results`).
A worker that dies mid-flight has its flight run again elsewhere by the scheduler; after the
scheduler's allowed failures the flight is a ``failed`` row naming why. Ctrl-C stops every flight of
the campaign on every worker (:func:`campaign.flight.stop`) and keeps every row written.
"""

from __future__ import annotations

import contextlib
import json
import time
import urllib.request
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from distributed import Client, LocalCluster, as_completed

from campaign import flight as flight_task
from campaign.flights import Flight
from campaign.progress import CampaignProgress
from campaign.results import Results, flight_row
from campaign.spec import CampaignSpec
from launcher.cpus import own_cpus

DASHBOARD_ADDRESS = "127.0.0.1:8787"
DASHBOARD_PROBE_S = 2.0
STOP_WAIT_S = 15.0
"""After Ctrl-C, how long the workers get to stop their stacks before the client goes."""
CAMPAIGN_FILE = "campaign.json"


def default_workers() -> int:
    """One worker per CPU this process may use."""
    return max(1, len(own_cpus()))


@contextlib.contextmanager
def connect(scheduler: str | None, workers: int | None) -> Iterator[Client]:
    """A client of the scheduler at ``scheduler``, or of a local cluster of ``workers`` processes."""
    if scheduler is not None:
        with Client(scheduler, timeout="10s") as client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers or default_workers(), threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=DASHBOARD_ADDRESS,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def dashboard_link(client: Client) -> str | None:
    """The Dask dashboard's address if it is up, else None: the scheduler's web server also runs
    without it (``--no-dashboard``: 404; without bokeh: a page saying it needs bokeh)."""
    if "dashboard" not in client.scheduler_info().get("services", {}):
        return None
    link = str(client.dashboard_link)
    try:
        with urllib.request.urlopen(link, timeout=DASHBOARD_PROBE_S) as answer:
            up = answer.status == 200 and b"needs bokeh" not in answer.read(4096)
    except (OSError, ValueError):
        return None
    return link if up else None


@dataclass(frozen=True)
class RunSummary:
    """What one ``campaign run`` did."""

    flights: int  # in the spec
    flown: int  # rows written now
    failed: int  # of those, not ok
    kept: int  # already had a row
    wall_s: float

    @property
    def flights_per_min(self) -> float | None:
        """Flights flown per minute of this run's wall time."""
        return self.flown / self.wall_s * 60.0 if self.flown and self.wall_s > 0 else None


def _write_campaign(out_dir: Path, spec: CampaignSpec, spec_path: Path | None) -> None:
    """DIR/campaign.json: the order of controllers and conditions, for the report."""
    record = {
        "name": spec.name,
        "spec": str(spec_path) if spec_path is not None else None,
        "controllers": [c.name for c in spec.controllers],
        "conditions": [c.name for c in spec.conditions],
        "seeds": list(spec.seeds),
    }
    (out_dir / CAMPAIGN_FILE).write_text(json.dumps(record, indent=1) + "\n")


def _stop_workers(client: Client, campaign_id: str, futures: list) -> None:  # type: ignore[type-arg]
    """Stop the campaign's flights on every worker and wait (a while) until none runs."""
    client.cancel(futures)
    with contextlib.suppress(Exception):
        client.run(flight_task.stop, campaign_id, wait=True)
    deadline = time.monotonic() + STOP_WAIT_S
    with contextlib.suppress(Exception):
        while any(client.processing().values()) and time.monotonic() < deadline:
            time.sleep(0.2)


def run(
    client: Client,
    spec: CampaignSpec,
    flights: list[Flight],
    out_dir: Path,
    retry_failed: bool = False,
    spec_path: Path | None = None,
    progress: CampaignProgress | None = None,
) -> RunSummary:
    """Fly every flight of ``flights`` that has no row in ``out_dir`` yet; the rows as they finish."""
    started_s = time.monotonic()
    out_dir = Path(out_dir).resolve()  # the workers write the run folders there
    out_dir.mkdir(parents=True, exist_ok=True)
    results = Results(out_dir)
    results.write_table()
    _write_campaign(out_dir, spec, spec_path)
    todo = [f for f in flights if not results.is_done(f, retry_failed)]
    progress = progress or CampaignProgress(spec.name, len(todo))
    if not todo:
        return RunSummary(len(flights), 0, 0, len(flights), time.monotonic() - started_s)
    campaign_id = uuid.uuid4().hex
    futures = {
        client.submit(flight_task.fly, f, str(out_dir), campaign_id, pure=False,
                      key=f"flight-{f.condition}-{f.controller}-{f.seed}-{campaign_id[:8]}"): f
        for f in todo
    }
    flown = failed = 0
    with progress:
        try:
            for future in as_completed(futures):
                f = futures[future]
                try:
                    row = future.result()
                except Exception as exc:  # the task itself died: a worker lost too often, an import error
                    reason = f"{type(exc).__name__}: {exc}"
                    row = flight_row(f, "failed", reason, None, "", None, str(f.run_path))
                if row is None:
                    continue
                results.add(row)
                progress.flight_done(row)
                flown += 1
                failed += row["status"] != "ok"
        except KeyboardInterrupt:
            _stop_workers(client, campaign_id, list(futures))
            raise
    return RunSummary(len(flights), flown, failed, len(flights) - len(todo), time.monotonic() - started_s)
