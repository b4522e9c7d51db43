"""The autopilot's HIL link (:class:`autopilot.hil.HilLink`) against a pymavlink peer playing the plant
over loopback UDP: a re-sent frame is answered again without running it or taking its GPS fix twice,
and a frame whose time goes back is a restarted plant, told to the handler before the frame runs.
"""

from __future__ import annotations

import asyncio

import pytest

from autopilot.hil import HilLink
from autopilot.topics import BaroSample, BatterySample, GnssFix, ImuSample, MagSample
from flightkit.addresses import LinkAddress
from flightkit.hil import HIL_SENSOR_ACCEL, HIL_SENSOR_GYRO
from flightkit.transport import MavlinkUdp, mavlink
from tests.protocol.services.harness import run

STILL_IMU = (0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4)  # accel m/s², gyro rad/s, mag gauss


class Recorder:
    """A frame handler that keeps what it is told, in order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int]] = []

    def on_gps(self, fix: GnssFix) -> None:
        self.calls.append(("gps", fix.time_us))

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[tuple[float, float, float, float], bool]:
        self.calls.append(("frame", imu.time_us))
        return (0.1, 0.2, 0.3, 0.4), True

    def on_frame_answered(self, time_us: int) -> None:
        pass

    def on_battery(self, battery: BatterySample) -> None:
        pass

    def on_plant_restart(self) -> None:
        self.calls.append(("restart", 0))


def test_resent_frames_are_answered_again_and_a_frame_back_in_time_is_a_restarted_plant() -> None:
    async def scenario() -> None:
        plant = await MavlinkUdp.open(LinkAddress("udpin", "127.0.0.1", 0), 1, 1)
        handler = Recorder()
        hil = HilLink(LinkAddress("udpout", "127.0.0.1", plant.local_port), 1, handler, lambda msg: None)
        await hil.open()
        try:
            async with asyncio.timeout(10):
                while plant.peer is None:  # the link's first HEARTBEAT tells the plant where it is
                    await plant.recv()

            async def frame(time_us: int, with_fix: bool = False) -> mavlink.MAVLink_message:
                """Send one frame's datagram (the fix first, as the plant does); the answer to it."""
                packets = []
                if with_fix:
                    gps = mavlink.MAVLink_hil_gps_message(time_us, 3, 473977420, 85455940, 488000, 50, 80,
                                                          0, 0, 0, 0, 65535, 12, 0, 0)
                    packets.append(gps.pack(plant.mav))
                sensor = mavlink.MAVLink_hil_sensor_message(time_us, *STILL_IMU, 1013.0, 0.0, 0.0, 15.0,
                                                            HIL_SENSOR_ACCEL | HIL_SENSOR_GYRO)
                packets.append(sensor.pack(plant.mav))
                plant.write(b"".join(packets))
                async with asyncio.timeout(5):
                    while (answer := await plant.recv()).get_type() != "HIL_ACTUATOR_CONTROLS":
                        pass
                return answer

            # WHEN a frame with a fix comes, is re-sent, the next one comes, and then one from time 0
            answers = [await frame(4000, with_fix=True), await frame(4000, with_fix=True), await frame(8000),
                       await frame(0)]
            # THEN each answer is stamped with its frame and carries the handler's motors
            assert [a.time_usec for a in answers] == [4000, 4000, 8000, 0]
            assert all(list(a.controls[:4]) == pytest.approx([0.1, 0.2, 0.3, 0.4]) for a in answers)
            # AND the re-sent frame ran once and its fix was taken once; the restart came before frame 0
            assert handler.calls == [
                ("gps", 4000), ("frame", 4000), ("frame", 8000), ("restart", 0), ("frame", 0),
            ]
            assert (hil.frames_run, hil.frames_repeated, hil.plant_restarts) == (3, 1, 1)
        finally:
            hil.close()
            plant.close()

    run(scenario)
