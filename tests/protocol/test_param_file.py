"""``autopilot --params FILE``: a parameter file sets the vehicle's values at start, a bad one is refused."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

from launcher.ports import free_udp_ports
from tests.conftest import ROOT, run_command

READ_TIMEOUT_S = 20.0


def _read_param(conn: mavutil.mavudp, name: str) -> float | None:
    deadline = time.monotonic() + READ_TIMEOUT_S
    while time.monotonic() < deadline:
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
        if msg is not None and msg.param_id == name:
            return float(msg.param_value)
    return None


def test_the_values_of_a_params_file_are_the_vehicles_and_persist(tmp_path: Path) -> None:
    # GIVEN a QGroundControl .params file and an autopilot started with it
    params = tmp_path / "tuned.params"
    params.write_text("# Vehicle-Id Component-Id Name Value Type\n1\t1\tLMPC_Q_POS_XY\t150.5\t9\n"
                      "1\t1\tNAV_ACC_RAD\t0.75\t9\n")
    sim_port, gcs_port, api_port = free_udp_ports(3)
    state = tmp_path / "state"
    argv = [sys.executable, "-m", "autopilot", "--sim", f"127.0.0.1:{sim_port}", "--state-dir", str(state),
            "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--api", f"udpout:127.0.0.1:{api_port}",
            "--params", str(params)]
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, dialect="common")
    with subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) as proc:
        try:
            # WHEN a ground station reads them THEN they are the file's; the others keep their defaults
            assert conn.wait_heartbeat(timeout=READ_TIMEOUT_S) is not None
            assert abs((_read_param(conn, "LMPC_Q_POS_XY") or 0.0) - 150.5) < 1e-4
            assert abs((_read_param(conn, "NAV_ACC_RAD") or 0.0) - 0.75) < 1e-6
            assert _read_param(conn, "COM_DL_LOSS_T") == 5.0
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(10)
            conn.close()
    # AND they are saved in the state folder as a parameter set over MAVLink is
    assert '"NAV_ACC_RAD": 0.75' in (state / "params.json").read_text()


def test_a_params_file_the_vehicle_refuses_is_one_line_naming_it(tmp_path: Path) -> None:
    unknown = tmp_path / "unknown.params"
    unknown.write_text("NO_SUCH_PARAM 1\n")
    out_of_range = tmp_path / "range.params"
    out_of_range.write_text("NAV_ACC_RAD 1e6\n")
    malformed = tmp_path / "malformed.params"
    malformed.write_text("NAV_ACC_RAD\n")
    for path, words in ((unknown, "unknown parameter NO_SUCH_PARAM"), (out_of_range, "out of range"),
                        (malformed, ":1: expected 'NAME VALUE'"), (tmp_path / "none.params", "cannot read")):
        sim_port, gcs_port, api_port = free_udp_ports(3)
        result = run_command("autopilot", "--sim", f"127.0.0.1:{sim_port}", "--state-dir", str(tmp_path),
                             "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--api", f"udpout:127.0.0.1:{api_port}",
                             "--params", str(path))
        lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
        assert result.returncode == 2, result.stderr
        assert len(lines) == 1 and words in lines[0] and str(path) in lines[0], result.stderr
