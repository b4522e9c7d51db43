"""End to end: campaigns of real stacks on a real Dask scheduler with two workers, and on a LocalCluster.

The flights are a short square (4 m, 2 m up, the campaign's start at 8 s); the same spec flown on
both clusters gives the same rows, a rerun flies nothing, a hung flight becomes a ``timeout`` row, and
Ctrl-C stops every stack on the workers and keeps the rows written.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from campaign.results import TABLE
from campaign.spec import CAMPAIGN_START_AT_S
from gcs.metrics import METRICS
from launcher.stack import Stack
from tests.conftest import ROOT
from tests.e2e.live import UNSEEDED, leftover_processes, wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(900)]
SPEC = """name = "tiny"
timeout_s = 240
controllers = ["mpc", "pid"]
seeds = [0, 1]
[mission]
side = 4
alt = 2
"""
CLUSTER_READY_S = 60.0


def _interruptible() -> None:
    """In the child: Ctrl-C raises KeyboardInterrupt, as in a terminal (a shell's background job, such as
    a test run started with ``&``, hands its children SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _spawn(argv: list[str], log: Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as out:
        return subprocess.Popen(argv, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=_interruptible)


def _kill(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)



@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A ``dask scheduler`` and two single-threaded ``dask worker`` processes on loopback; its address."""
    root = tmp_path_factory.mktemp("dask")
    address_file = root / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = [_spawn([*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(address_file)], root / "scheduler.log")]
    try:
        wait_for(address_file.exists, CLUSTER_READY_S, "the scheduler's address")
        address = json.loads(address_file.read_text())["address"]
        for name in ("w1", "w2"):
            procs.append(_spawn([*dask, "worker", address, "--nthreads", "1", "--no-dashboard", "--host",
                                 "127.0.0.1", "--name", name], root / f"{name}.log"))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=CLUSTER_READY_S)
        yield address
    finally:
        for proc in reversed(procs):
            _kill(proc)


def campaign(*args: str, timeout_s: float = 600) -> tuple[subprocess.CompletedProcess[str], float]:
    """``python -m campaign ARGS`` to its end, and its wall time."""
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "campaign", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout_s)
    return done, time.monotonic() - started


def rows(out: Path) -> dict[tuple[str, str, int], dict]:  # type: ignore[type-arg]
    return {(r["condition"], r["controller"], r["seed"]): r for r in pq.read_table(out / TABLE).to_pylist()}


SEEDED = [m.key for m in METRICS if m.key not in UNSEEDED]
"""Every metric the e2e same-seed test compares."""


def assert_same_flight(a: dict, b: dict, what: object) -> None:  # type: ignore[type-arg]
    """Every seeded metric of ``b`` is that of ``a`` (to the last digits; None where ``a`` has none)."""
    assert [k for k in SEEDED if a[k] is None] == [k for k in SEEDED if b[k] is None], what
    numbers = [k for k in SEEDED if a[k] is not None]
    assert {k: b[k] for k in numbers} == pytest.approx({k: a[k] for k in numbers}, rel=1e-9, abs=1e-12), what


@pytest.fixture(scope="module")
def flown(scheduler: str, tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """The tiny spec flown on the scheduler's two workers, then on a LocalCluster of two."""
    root = tmp_path_factory.mktemp("campaign")
    spec = root / "tiny.toml"
    spec.write_text(SPEC)
    on_scheduler, wall_s = campaign("run", str(spec), "--out", str(root / "dask"), "--scheduler", scheduler)
    assert on_scheduler.returncode == 0, on_scheduler.stderr[-3000:]
    local, _ = campaign("run", str(spec), "--out", str(root / "local"), "--workers", "2")
    assert local.returncode == 0, local.stderr[-3000:]
    return {"root": root, "spec": spec, "wall_s": wall_s, "stdout": on_scheduler.stdout}


def test_a_campaign_across_two_workers_has_one_ok_row_per_flight_from_both(flown: dict) -> None:  # type: ignore[type-arg]
    table = rows(flown["root"] / "dask")
    assert set(table) == {("nominal", c, s) for c in ("mpc", "pid") for s in (0, 1)}
    assert all(r["status"] == "ok" for r in table.values()), [r["reason"] for r in table.values()]
    assert len({r["worker"] for r in table.values()}) == 2  # both workers flew flights
    for (_, controller, seed), r in table.items():
        expected = (controller, CAMPAIGN_START_AT_S, 1.0)
        assert (r["controller_type"], r["start_at_s"], r["sitl.mass_scale"]) == expected
        assert r["wall_s"] > 0 and r["sim_s"] > 0 and r["cross_track_straight_rmse_m"] is not None
        run_dir = flown["root"] / "dask" / "runs" / "nominal" / controller / str(seed)
        assert json.loads((run_dir / "summary.json").read_text())["seed"] == seed
        assert not list(run_dir.glob("*.png"))  # a campaign draws no figures per flight
    assert leftover_processes(flown["root"]) == []


def test_the_rows_equal_those_of_the_same_spec_on_a_local_cluster(flown: dict) -> None:  # type: ignore[type-arg]
    on_scheduler, local = rows(flown["root"] / "dask"), rows(flown["root"] / "local")
    assert set(on_scheduler) == set(local)
    for key, a in on_scheduler.items():
        b = local[key]
        assert (b["status"], b["settings_hash"]) == ("ok", a["settings_hash"])
        assert_same_flight(a, b, key)


def test_a_campaign_flight_is_the_flight_flystack_flies_for_that_seed(scheduler: str, tmp_path: Path) -> None:
    # GIVEN a campaign flight climbing at 20 s, the start `flystack fly` uses (its ground station, started
    # after the autopilot, may be set up only after 8 s: tests/e2e fly the default start)
    spec = tmp_path / "one.toml"
    spec.write_text(SPEC.replace('["mpc", "pid"]', '["pid"]').replace("[0, 1]", "[1]") + "start_at = 20\n")
    done, _ = campaign("run", str(spec), "--out", str(tmp_path / "campaign"), "--scheduler", scheduler)
    assert done.returncode == 0, done.stderr
    (row,) = rows(tmp_path / "campaign").values()

    # WHEN the launcher flies that seed as `flystack fly` does
    async def fly() -> int:
        gcs_args = ["fly-square", "--side", "4", "--alt", "2", "--controller", "pid", "--seed", "1",
                    "--out", str(tmp_path / "flystack")]
        async with Stack(tmp_path / "flystack", controller="pid", seed=1, gcs_args=gcs_args) as stack:
            return await stack.wait_gcs()

    assert asyncio.run(fly()) == 0
    # THEN both flew the same flight
    summary = json.loads((tmp_path / "flystack" / "summary.json").read_text())
    assert summary["start_acked_vehicle_time_s"] < 20 and row["start_acked_vehicle_time_s"] < 20
    assert_same_flight(row, summary["metrics"], "a flight of the launcher")


def test_the_same_command_again_flies_nothing_and_is_quick(flown: dict, scheduler: str) -> None:  # type: ignore[type-arg]
    out = flown["root"] / "dask"
    before = rows(out)
    again, wall_s = campaign("run", str(flown["spec"]), "--out", str(out), "--scheduler", scheduler)
    assert again.returncode == 0, again.stderr
    assert "0 flown (0 not ok), 4 already had a row" in again.stdout
    assert rows(out) == before
    assert wall_s < 0.5 * flown["wall_s"], (wall_s, flown["wall_s"])


def test_a_flight_over_its_time_is_stopped_and_recorded_as_a_timeout(scheduler: str, tmp_path: Path) -> None:
    spec = tmp_path / "short.toml"
    spec.write_text(SPEC.replace("timeout_s = 240", "timeout_s = 3").replace('["mpc", "pid"]', '["pid"]')
                    .replace("[0, 1]", "[0]"))
    done, _ = campaign("run", str(spec), "--out", str(tmp_path / "out"), "--scheduler", scheduler)
    assert done.returncode == 0, done.stderr
    (row,) = rows(tmp_path / "out").values()
    assert row["status"] == "timeout"
    assert row["reason"].startswith("not done within 3 s (wall): every process stopped")
    assert "timeout: nominal pid seed 0" in done.stdout
    assert leftover_processes(tmp_path) == []


def test_ctrl_c_stops_every_stack_on_the_workers_and_keeps_the_rows(scheduler: str, tmp_path: Path) -> None:
    # GIVEN a campaign of two flights one after the other, the first one done and the second in the air
    spec = tmp_path / "two.toml"
    spec.write_text(SPEC.replace('["mpc", "pid"]', '["mpc"]').replace("[0, 1]", "[0, 1, 2, 3]"))
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "campaign", "run", str(spec), "--out", str(out), "--scheduler", scheduler]
    proc = _spawn(argv, tmp_path / "campaign.log")
    try:
        wait_for(lambda: (out / TABLE).exists() and len(pq.read_table(out / TABLE)) >= 1, 300, "a row")
        flying = lambda: [p for p in out.glob("runs/*/*/*/autopilot.log") if "ready:" in p.read_text()  # noqa: E731
                          and not (p.parent / "summary.json").exists()]
        wait_for(lambda: bool(flying()), 120, "a flight in the air")
        # WHEN the user presses Ctrl-C
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(60)
    finally:
        _kill(proc)
    # THEN it says so, no process of any flight is left on the workers, and the rows written are kept
    assert proc.returncode == 130, (tmp_path / "campaign.log").read_text()[-2000:]
    assert "interrupted: every stack stopped" in (tmp_path / "campaign.log").read_text()
    wait_for(lambda: leftover_processes(out) == [], 20, "the workers to stop their stacks")
    kept = rows(out)
    assert 1 <= len(kept) < 4 and all(r["status"] == "ok" for r in kept.values())
