"""MAVLink packets as a plain pymavlink peer packs them, signed or not: for tests that must send what a
careful client never would (unsigned, signed with another key, replayed, from a forged stream)."""

from __future__ import annotations

from flightkit.signing import wall_timestamp
from flightkit.transport import mavlink

GCS_SYSID, GCS_COMPID = 255, 190


def packed(
    msg: mavlink.MAVLink_message,
    key: bytes | None,
    timestamp: int = 0,
    link_id: int = 0,
    sysid: int = GCS_SYSID,
    compid: int = GCS_COMPID,
) -> bytes:
    """``msg`` packed by a bare pymavlink ``MAVLink`` set up as pymavlink documents signing
    (``secret_key``, ``link_id``, ``timestamp`` (0: now), ``sign_outgoing``); ``key`` None: unsigned."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.link_id = link_id
        mav.signing.timestamp = timestamp or wall_timestamp()
        mav.signing.sign_outgoing = True
    return msg.pack(mav)


def signature_timestamp(msg: mavlink.MAVLink_message) -> int:
    """The timestamp in the signature of a received signed packet (10 µs ticks since 2015)."""
    return int.from_bytes(msg.get_msgbuf()[-12:-6], "little")
