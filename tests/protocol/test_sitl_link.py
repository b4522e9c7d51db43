"""The real ``sitl`` process on its HIL link, driven by a real pymavlink peer over loopback UDP.

Each test starts ``python -m sitl --speed 0`` on a free port and plays the autopilot with
:class:`flightkit.transport.MavlinkUdp` in udpout mode (shared/CONTRACT.md "Plant ⇄ autopilot").
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence

import pytest

from flightkit.addresses import LinkAddress
from flightkit.transport import MavlinkUdp, mavlink
from tests.conftest import ROOT

pytestmark = pytest.mark.timeout(60)

PERIOD_US = 4000  # the default IMU frame
PEER_SYSID = 7


class SitlProcess:
    """A running ``sitl`` with its stderr collected line by line."""

    def __init__(self, args: Sequence[str]) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sitl", "--listen", f"127.0.0.1:{self.port}", "--speed", "0", *args],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))

    def wait_for_line(self, text: str, timeout_s: float = 20.0) -> str:
        """The first stderr line containing ``text``; fails after the timeout or if the process dies."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if text in line:
                    return line
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.02)
        raise AssertionError(f"no line with {text!r} from sitl; stderr: {self.lines}")

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> int:
        """Send ``sig`` and wait for the exit status."""
        self.proc.send_signal(sig)
        code = self.proc.wait(timeout_s)
        self._reader.join(timeout_s)
        return code

    def kill(self) -> None:
        """Make sure the process is gone."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


@pytest.fixture
def start_sitl() -> Iterator[Callable[..., SitlProcess]]:
    """Start ``sitl`` processes (extra flags as arguments), ready to talk; all killed afterwards."""
    started: list[SitlProcess] = []

    def start(*args: str) -> SitlProcess:
        sitl = SitlProcess(args)
        started.append(sitl)
        sitl.wait_for_line("ready:")
        return sitl

    yield start
    for sitl in started:
        sitl.kill()


async def _peer(port: int) -> MavlinkUdp:
    link = await MavlinkUdp.open(LinkAddress("udpout", "127.0.0.1", port), PEER_SYSID, 1)
    link.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
    return link


async def _next(
    link: MavlinkUdp, kind: str = "HIL_SENSOR", timeout_s: float = 2.0
) -> mavlink.MAVLink_message:
    deadline = time.monotonic() + timeout_s
    while True:
        msg = await link.recv(max(0.0, deadline - time.monotonic()))
        if msg.get_type() == kind:
            return msg


async def _drain(link: MavlinkUdp, duration_s: float) -> list[mavlink.MAVLink_message]:
    """Everything received during ``duration_s`` of wall time."""
    out = []
    deadline = time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            out.append(await link.recv(left))
        except TimeoutError:
            break
    return out


def _answer(
    link: MavlinkUdp, time_us: int, controls: Sequence[float] = (0.0,) * 4, armed: bool = False
) -> None:
    mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    link.mav.hil_actuator_controls_send(time_us, [*controls, *([0.0] * 12)], mode, 1)


async def _lockstep(
    link: MavlinkUdp, first: mavlink.MAVLink_message, frames: int, controls: Sequence[float] = (0.0,) * 4,
    armed: bool = False,
) -> tuple[mavlink.MAVLink_message, list[mavlink.MAVLink_message]]:
    """Answer ``frames`` frames starting with ``first``; (the next HIL_SENSOR, everything received)."""
    received = []
    sensor = first
    for _ in range(frames):
        _answer(link, sensor.time_usec, controls, armed)
        while True:
            msg = await link.recv(2.0)
            received.append(msg)
            if msg.get_type() == "HIL_SENSOR" and msg.time_usec != sensor.time_usec:
                break
        assert msg.time_usec == sensor.time_usec + PERIOD_US
        sensor = msg
    return sensor, received


def test_lockstep_advances_one_imu_period_per_answer_and_never_without_one(start_sitl) -> None:
    sitl = start_sitl()

    async def scenario() -> None:
        link = await _peer(sitl.port)
        first = await _next(link)
        # GIVEN the first frame at t = 0, stamped with the autopilot's sysid
        assert first.time_usec == 0
        assert (first.get_srcSystem(), first.get_srcComponent()) == (PEER_SYSID, 1)
        # WHEN 250 frames (1 s) are answered
        pending, received = await _lockstep(link, first, 250)
        # THEN time advanced exactly 250 periods, with GPS at 10 Hz and truth at 50 Hz
        assert pending.time_usec == 250 * PERIOD_US
        kinds = [m.get_type() for m in received]
        assert kinds.count("HIL_GPS") == 10 and kinds.count("HIL_STATE_QUATERNION") == 50
        # WHEN the pending frame is left unanswered for 0.3 s
        waiting = await _drain(link, 0.3)
        # THEN only that frame comes again (re-sent on the timeout), never a newer one
        sensors = [m for m in waiting if m.get_type() == "HIL_SENSOR"]
        assert len(sensors) >= 2
        assert {m.time_usec for m in sensors} == {pending.time_usec}
        link.close()

    asyncio.run(scenario())


def test_an_unanswered_frame_is_resent_identically_and_stale_answers_are_ignored(start_sitl) -> None:
    sitl = start_sitl()

    async def scenario() -> None:
        link = await _peer(sitl.port)
        pending, _ = await _lockstep(link, await _next(link), 10)
        # GIVEN our answer to the pending frame was lost, and an old answer arrives instead
        _answer(link, pending.time_usec - PERIOD_US, (1.0,) * 4, armed=True)
        # WHEN we wait
        again = await _next(link, timeout_s=1.0)
        # THEN the same bytes come again and, once answered, the loop goes on
        assert again.get_msgbuf() == pending.get_msgbuf()
        after, _ = await _lockstep(link, again, 5)
        assert after.time_usec == pending.time_usec + 5 * PERIOD_US
        link.close()

    asyncio.run(scenario())
    assert sitl.stop() == 0
    summary = sitl.wait_for_line("stopped:")
    assert "ignored answers 0" not in summary and "resends 0," not in summary


def test_a_restarted_autopilot_on_a_new_port_takes_over_once_the_old_one_is_silent(start_sitl) -> None:
    sitl = start_sitl()

    async def scenario() -> None:
        old = await _peer(sitl.port)
        pending, _ = await _lockstep(old, await _next(old), 20)
        old_port = old.local_port
        old.close()  # GIVEN the autopilot dies with a frame pending
        # WHEN a new one starts on another port and says hello at once
        new = await _peer(sitl.port)
        assert new.local_port != old_port
        # THEN it is not heard while the old one may still be alive (silent less than 1 s)
        with pytest.raises(TimeoutError):
            await _next(new, timeout_s=0.5)
        # WHEN its next heartbeat comes after the old one's silence passed 1 s
        await asyncio.sleep(0.6)
        new.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
        resent = await _next(new, timeout_s=1.0)
        # THEN it gets the pending frame and the loop goes on with it
        assert resent.time_usec == pending.time_usec
        after, _ = await _lockstep(new, resent, 10)
        assert after.time_usec == pending.time_usec + 10 * PERIOD_US
        new.close()

    asyncio.run(scenario())
    assert sitl.stop() == 0
    assert "peer changes 1," in sitl.wait_for_line("stopped:")


def test_a_live_autopilot_cannot_be_taken_over(start_sitl) -> None:
    sitl = start_sitl("--no-noise")

    async def scenario() -> None:
        autopilot = await _peer(sitl.port)
        sensor = await _next(autopilot)
        # GIVEN another sender that says hello and answers the pending frame with full throttle, armed
        intruder = await _peer(sitl.port)
        _answer(intruder, sensor.time_usec, (1.0,) * 4, armed=True)
        # THEN the autopilot keeps the loop: its (disarmed) answers drive the plant, still on the ground
        sensor, received = await _lockstep(autopilot, sensor, 250)
        truth = [m for m in received if m.get_type() == "HIL_STATE_QUATERNION"][-1]
        assert truth.alt == 488_000
        # AND the intruder hears nothing
        assert [m for m in await _drain(intruder, 0.2) if m.get_type() == "HIL_SENSOR"] == []
        autopilot.close()
        intruder.close()

    asyncio.run(scenario())
    assert "one plant serves one autopilot" in sitl.wait_for_line("WARNING")
    assert sitl.stop() == 0
    summary = sitl.wait_for_line("stopped:")
    assert "peer changes 0," in summary and "foreign datagrams dropped 2," in summary


def test_garbage_datagrams_are_dropped_and_counted_and_the_loop_keeps_running(start_sitl) -> None:
    sitl = start_sitl()
    heartbeat = mavlink.MAVLink(None, 9, 1).heartbeat_encode(2, 0, 0, 0, 0).pack(mavlink.MAVLink(None, 9, 1))
    bad_crc = heartbeat[:-1] + bytes([heartbeat[-1] ^ 0xFF])

    async def scenario() -> None:
        link = await _peer(sitl.port)
        pending, _ = await _lockstep(link, await _next(link), 5)
        # WHEN garbage, a truncated packet and a packet with a bad CRC arrive from the autopilot's port
        for junk in (b"\x00\x01garbage\xff" * 10, heartbeat[:7], bad_crc):
            link.write(junk)
        # THEN the plant keeps answering us
        after, _ = await _lockstep(link, pending, 20)
        assert after.time_usec == pending.time_usec + 20 * PERIOD_US
        link.close()

    asyncio.run(scenario())
    assert sitl.proc.poll() is None
    assert sitl.stop() == 0
    assert "malformed datagrams dropped 3," in sitl.wait_for_line("stopped:")


def test_motors_run_only_while_armed_and_nan_counts_as_zero(start_sitl) -> None:
    sitl = start_sitl("--no-noise")

    async def altitude_after(link: MavlinkUdp, sensor, controls: Sequence[float], armed: bool):
        sensor, received = await _lockstep(link, sensor, 250, controls, armed)
        truth = [m for m in received if m.get_type() == "HIL_STATE_QUATERNION"][-1]
        return sensor, truth.alt

    async def scenario() -> None:
        link = await _peer(sitl.port)
        sensor = await _next(link)
        sensor, disarmed_alt = await altitude_after(link, sensor, (1.0,) * 4, armed=False)
        sensor, nan_alt = await altitude_after(link, sensor, (math.nan,) * 4, armed=True)
        sensor, armed_alt = await altitude_after(link, sensor, (1.0,) * 4, armed=True)
        assert disarmed_alt == nan_alt == 488_000  # mm AMSL: still on the ground at home
        assert armed_alt > 488_000 + 1000
        link.close()

    asyncio.run(scenario())
    assert sitl.stop() == 0
    assert "NaN controls 1000," in sitl.wait_for_line("stopped:")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_it_cleanly_with_a_summary(start_sitl, sig: int) -> None:
    sitl = start_sitl()

    async def scenario() -> None:
        link = await _peer(sitl.port)
        await _lockstep(link, await _next(link), 25)
        link.close()

    asyncio.run(scenario())
    assert sitl.stop(sig) == 0
    summary = sitl.wait_for_line("stopped:")
    assert "sim time 0.100 s" in summary and "frames 25," in summary


def test_a_signal_before_any_autopilot_stops_it_cleanly(start_sitl) -> None:
    sitl = start_sitl()
    assert sitl.stop() == 0
    assert "sim time 0.000 s" in sitl.wait_for_line("stopped:")
