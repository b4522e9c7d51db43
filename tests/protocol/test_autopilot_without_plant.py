"""An autopilot started before (or without) its plant says what it waits for, as PX4 SITL does."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from launcher.ports import free_udp_ports
from tests.conftest import ROOT

WAIT_S = 120.0  # a net: the autopilot says it at once, but a loaded machine takes long to start Python


def test_an_autopilot_without_a_plant_warns_that_it_is_waiting_for_it(tmp_path: Path) -> None:
    # GIVEN no plant on the --sim port WHEN the autopilot runs for a while
    sim_port, gcs_port, api_port = free_udp_ports(3)
    argv = [sys.executable, "-m", "autopilot", "--sim", f"127.0.0.1:{sim_port}", "--state-dir", str(tmp_path),
            "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--api", f"udpout:127.0.0.1:{api_port}"]
    log_path = tmp_path / "autopilot.log"
    with open(log_path, "w") as log, subprocess.Popen(argv, cwd=ROOT, stdout=log, stderr=log) as proc:
        deadline = time.monotonic() + WAIT_S
        try:
            while "waiting for the plant" not in log_path.read_text() and time.monotonic() < deadline:
                time.sleep(0.2)
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(10)
    # THEN it names the address it listens for within seconds, and still stops cleanly
    text = log_path.read_text()
    assert f"waiting for the plant at udpout:127.0.0.1:{sim_port}: no frame yet (is sitl running?)" in text
    assert proc.returncode == 0
