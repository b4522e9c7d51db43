"""The launcher owns process lifetimes: nothing is left behind after a crash or Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, processes_mentioning
from tests.e2e.live import leftover_processes, wait_for

pytestmark = pytest.mark.e2e



def _log_has(path: Path, text: str) -> bool:
    return path.exists() and text in path.read_text(errors="replace")


def _start_flystack(run_dir: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "launcher", "fly", "--controller", "mpc", "--out", str(run_dir),
         "--", "--timeout", "120"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )


def _stop(proc: subprocess.Popen[str], run_dir: Path) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    for pid in leftover_processes(run_dir):
        os.kill(pid, signal.SIGKILL)


def test_crashed_component_stops_the_run_and_leaves_no_process(tmp_path: Path) -> None:
    # GIVEN a run in flight
    run_dir = tmp_path / "crash-run"
    proc = _start_flystack(run_dir)
    try:
        wait_for(lambda: _log_has(run_dir / "autopilot.log", "ready:"), 60, "the autopilot to be ready")
        wait_for(lambda: (run_dir / "gcs.log").exists(), 30, "the ground station to start")
        autopilot = [p for p in processes_mentioning(str(run_dir)) if b"autopilot" in
                     Path(f"/proc/{p}/cmdline").read_bytes() and b"launcher" not in
                     Path(f"/proc/{p}/cmdline").read_bytes()]
        assert len(autopilot) == 1
        # WHEN the autopilot crashes
        os.kill(autopilot[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
        # THEN the launcher names the crash, fails, and every process of the run is gone
        assert proc.returncode != 0
        assert "autopilot exited" in err
        assert leftover_processes(run_dir) == []
    finally:
        _stop(proc, run_dir)


def test_sigint_stops_every_process(tmp_path: Path) -> None:
    # GIVEN a run whose processes have all started (the ground station first, the autopilot last)
    run_dir = tmp_path / "sigint-run"
    proc = _start_flystack(run_dir)
    try:
        wait_for(lambda: (run_dir / "autopilot.log").exists(), 60, "the autopilot to start")
        time.sleep(1.0)
        # WHEN the user presses Ctrl-C
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=60)
        # THEN it exits as interrupted and leaves nothing behind, logs kept
        assert proc.returncode == 130
        assert leftover_processes(run_dir) == []
        assert (run_dir / "sitl.log").exists() and (run_dir / "autopilot.log").exists()
    finally:
        _stop(proc, run_dir)
