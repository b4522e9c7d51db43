"""The command line: one clear line and status 2 for bad input, 1 for a failed operation, 130 on Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.cli import main

ROOT = Path(__file__).resolve().parents[3]


def run_gcs(*args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
    return subprocess.Popen([sys.executable, "-m", "gcs", *args], cwd=ROOT, env=env, text=True, **pipes)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["fly-square", "--bogus"], "gcs: error: unrecognized arguments: --bogus"),
        (["fly-square", "--side", "ten"], "gcs fly-square: error: argument --side: 'ten' is not a number"),
        (["fly-square", "--alt", "-5"], "argument --alt: '-5' must be > 0"),
        (["fly-square", "--controller", "nope"], "argument --controller: invalid choice: 'nope'"),
        (["status", "--connect", "udpout:127.0.0.1:70000"], "port '70000' is not a number 0-65535"),
        (["arm", "--connect", "tcp:127.0.0.1:5760"], "scheme 'tcp' is not udpout, udpin or udp"),
        (["param", "set", "NAV_ACC_RAD"], "gcs param set: error: the following arguments are required: VAL"),
        (["param", "set", "NAV_ACC_RAD", "nan"], "'nan' is not a finite number"),
        (["mission", "upload"], "the following arguments are required: FILE"),
        (["mission", "clear", "x.txt"], "unrecognized arguments: x.txt"),
        (["param", "get", "--wait", "1"], "the following arguments are required: NAME"),
        (["report", "--out", "r"], "the following arguments are required: RUN_DIR"),
        ([], "the following arguments are required: COMMAND"),
        (["fly-square", "--out", "/proc/no/such"], "argument --out: cannot make folder /proc/no/such"),
        (["mission", "download", "/no/such/folder/x.txt"], "cannot write /no/such/folder/x.txt"),
        (["param", "get", "THIS_NAME_IS_TOO_LONG"], "longer than MAVLink's 16 characters"),
    ],
)
def test_bad_flags_and_addresses_give_one_line_and_status_2(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(argv)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err


def test_unreadable_mission_file_fails_before_any_traffic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    started = time.monotonic()
    status = main(["mission", "upload", str(tmp_path / "none.txt"), "--connect", "udpin:127.0.0.1:0"])
    assert status == 2 and time.monotonic() - started < 1.0
    assert "cannot read" in capsys.readouterr().err


def test_no_vehicle_is_one_line_and_status_1(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["status", "--connect", "udpin:127.0.0.1:0", "--wait", "0.3"]) == 1
    err = capsys.readouterr().err
    assert err == "gcs status: error: no vehicle heard on udpin:127.0.0.1:0 within 0.3 s\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["param", "get", "--wait", "0.3", "CTRL_TYPE", "--connect", "udpin:127.0.0.1:0"],
        ["param", "--wait", "0.3", "--connect", "udpin:127.0.0.1:0", "get", "CTRL_TYPE"],
        ["mission", "--wait", "0.3", "clear", "--connect", "udpin:127.0.0.1:0"],
    ],
    ids=["between the action and its operand", "before the action", "on both sides"],
)
def test_options_may_come_around_an_action(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    # the command line parses (status 1: no vehicle within the 0.3 s asked for, not 2: a usage error)
    assert main(argv) == 1
    assert "no vehicle heard on udpin:127.0.0.1:0 within 0.3 s" in capsys.readouterr().err


def test_fly_square_without_vehicle_keeps_its_logs_and_exits_1(tmp_path: Path) -> None:
    proc = run_gcs("fly-square", "--connect", "udpin:127.0.0.1:0", "--timeout", "0.5", "--out", str(tmp_path))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert err.splitlines()[-1] == "gcs fly-square: error: no vehicle heard on udpin:127.0.0.1:0 within 0.5 s"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["result"], summary["exit_status"]) == ("failed", 1)
    assert (tmp_path / "telemetry.tlog").exists() and (tmp_path / "telemetry.csv").exists()


def test_ctrl_c_flushes_the_logs_and_exits_130(tmp_path: Path) -> None:
    proc = run_gcs("fly-square", "--connect", "udpin:127.0.0.1:0", "--timeout", "60", "--out", str(tmp_path))
    deadline = time.monotonic() + 30
    while not (tmp_path / "telemetry.tlog").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert err.splitlines()[-1] == "gcs fly-square: interrupted"
    assert json.loads((tmp_path / "summary.json").read_text())["result"] == "interrupted"


def test_port_in_use_is_one_line_and_status_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        link = f"udpin:127.0.0.1:{busy.getsockname()[1]}"
        assert main(["status", "--connect", link]) == 2
        assert main(["fly-square", "--connect", link, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("port in use" in line for line in err)
    assert err[1].startswith("gcs fly-square: error: cannot bind 127.0.0.1:")


def test_the_station_starts_without_loading_the_plotting_library() -> None:
    # The vehicle's clock runs (unthrottled) while `gcs fly-square` starts: matplotlib, a second of
    # imports on a loaded machine, waits until the figures are drawn
    probe = "import sys, gcs.cli; print('matplotlib' in sys.modules)"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    loaded = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, env=env, text=True, capture_output=True, check=True
    )
    assert loaded.stdout.strip() == "False"
