"""Bad invocations get one clear line and a non-zero exit, for every command."""

from __future__ import annotations

import socket

import pytest

from tests.conftest import run_command


def _one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line, got: {stderr!r}"
    return lines[0]


@pytest.mark.parametrize(
    ("module", "args"),
    [("sitl", []), ("autopilot", []), ("gcs", ["fly-square"]), ("launcher", ["fly"])],
)
def test_unknown_flag_gives_one_line_and_exit_2(module: str, args: list[str]) -> None:
    result = run_command(module, *args, "--no-such-flag")
    assert result.returncode == 2
    assert "no-such-flag" in _one_error_line(result.stderr)


@pytest.mark.parametrize(
    ("module", "args"),
    [
        ("sitl", ["--listen", "not-an-address"]),
        ("autopilot", ["--sim", "127.0.0.1:99999"]),
        ("autopilot", ["--gcs", "tcp:127.0.0.1:14550"]),
    ],
)
def test_malformed_address_gives_one_line(module: str, args: list[str]) -> None:
    result = run_command(module, *args)
    assert result.returncode != 0
    assert "address" in _one_error_line(result.stderr) or "link" in result.stderr


def test_port_in_use_gives_one_line() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        result = run_command("sitl", "--listen", f"127.0.0.1:{port}")
    assert result.returncode != 0
    assert "in use" in _one_error_line(result.stderr)


@pytest.mark.parametrize(
    ("module", "args", "why"),
    [
        ("autopilot", ["--signing-key-file", "/no/such/key"], "No such file"),
        ("autopilot", ["--signing-key-file", "{short}"], "64 hex digits"),
        ("autopilot", ["--signing-key-file", "{zeros}"], "all-zero key means no key"),
        ("gcs", ["status", "--signing-key-file", "{short}"], "64 hex digits"),
        ("gcs", ["signing", "setup", "--key-file", "/no/such/key"], "No such file"),
    ],
)
def test_a_bad_signing_key_file_gives_one_line(module: str, args: list[str], why: str, tmp_path) -> None:
    files = {"short": tmp_path / "short.hex", "zeros": tmp_path / "zeros.hex"}
    files["short"].write_text("abc123")
    files["zeros"].write_text("0" * 64)
    result = run_command(module, *(a.format(**{k: str(v) for k, v in files.items()}) for a in args))
    assert result.returncode == 2
    line = _one_error_line(result.stderr)
    assert why in line and "abc123" not in line  # what the file holds is never shown
