"""The autopilot's HIL link (autopilot.hil) takes each frame of the plant once, re-sent or not."""

from __future__ import annotations

from autopilot.hil import HilLink
from autopilot.topics import GnssFix
from flightkit.addresses import LinkAddress
from flightkit.airframe import load_airframe
from flightkit.transport import mavlink
from sitl.plant import Plant, PlantConfig


class Fixes:
    """A frame handler that keeps the GPS fixes it is given."""

    def __init__(self) -> None:
        self.fixes: list[GnssFix] = []

    def on_gps(self, fix: GnssFix) -> None:
        self.fixes.append(fix)


def gps_messages(count: int) -> list[mavlink.MAVLink_message]:
    """The HIL_GPS of a plant standing at home, decoded, ``count`` of them (10 Hz)."""
    plant = Plant(PlantConfig(load_airframe()).noiseless())
    decoder = mavlink.MAVLink(None)
    out: list[mavlink.MAVLink_message] = []
    while len(out) < count:
        out += [m for m in (decoder.decode(bytearray(p)) for p in plant.frame()) if m.get_type() == "HIL_GPS"]
        plant.advance((0.0, 0.0, 0.0, 0.0))
    return out


def test_the_fix_of_a_resent_frame_is_taken_once() -> None:
    # GIVEN the link (no socket: messages handed in as the transport would)
    handler = Fixes()
    link = HilLink(LinkAddress("udpout", "127.0.0.1", 9), 1, handler, lambda msg: None)  # type: ignore[arg-type]
    first, second = gps_messages(2)
    # WHEN the plant re-sends the frame of the first fix (its answer was late) and then sends the next
    for msg in (first, first, second):
        link._on_message(msg, None)  # type: ignore[arg-type]
    # THEN the estimator's origin counts each fix once (a second count made the origin, and every
    # flight after it, depend on the machine's load)
    assert len(handler.fixes) == 2
