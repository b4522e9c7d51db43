"""The signing state without sockets: keys, the timestamp's clock, and what pymavlink's codec takes."""

from __future__ import annotations

from pathlib import Path

import pytest

from flightkit.signing import (
    SIGNING_EPOCH_S,
    TICKS_PER_S,
    Signing,
    SigningKeyError,
    VerifyingMAVLink,
    read_key_file,
)
from flightkit.transport import mavlink

KEY = bytes(range(32))


def test_a_key_file_holds_64_hex_digits_and_says_why_not(tmp_path: Path) -> None:
    good = tmp_path / "good"
    good.write_text(KEY.hex().upper() + "\n")
    assert read_key_file(good) == KEY
    for text in ("", KEY.hex()[:-1], "zz" * 32, KEY.hex() + "00"):
        (tmp_path / "bad").write_text(text)
        with pytest.raises(SigningKeyError, match="64 hex digits"):
            read_key_file(tmp_path / "bad")
    with pytest.raises(SigningKeyError, match="cannot read"):
        read_key_file(tmp_path / "missing")


def test_the_timestamp_never_lags_the_wall_clock_and_only_grows() -> None:
    now_s = [SIGNING_EPOCH_S + 100.0]
    signing = Signing(KEY, wall_clock=lambda: now_s[0])
    assert signing.timestamp == 100 * TICKS_PER_S
    signing.timestamp += 1  # what pymavlink does per signed packet
    assert signing.timestamp == 100 * TICKS_PER_S + 1
    now_s[0] -= 50.0  # the clock steps back: the timestamp does not
    assert signing.timestamp == 100 * TICKS_PER_S + 1
    signing.set_key(KEY, timestamp=200 * TICKS_PER_S)  # a stored or SETUP_SIGNING timestamp ahead
    assert signing.timestamp == 200 * TICKS_PER_S


def test_the_all_zero_key_means_no_key_and_the_key_is_never_shown() -> None:
    signing = Signing(bytes(32))
    assert not signing.keyed
    signing.set_key(KEY)
    assert signing.keyed and KEY.hex() not in repr(signing) and "keyed" in repr(signing)
    with pytest.raises(SigningKeyError):
        signing.set_key(KEY[:16])


def test_links_share_the_key_and_the_replay_table_but_sign_with_their_own_link_id() -> None:
    shared = Signing(KEY)
    sender_a = VerifyingMAVLink(None, shared.link(0), 1, 1)
    sender_b = VerifyingMAVLink(None, shared.link(1), 1, 1)
    heartbeat = mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)
    packet_a, packet_b = bytearray(heartbeat.pack(sender_a)), bytearray(heartbeat.pack(sender_b))
    assert (packet_a[-13], packet_b[-13]) == (0, 1)  # the link id in each signature
    receiver = Signing(KEY)
    first, second = VerifyingMAVLink(None, receiver.link(0)), VerifyingMAVLink(None, receiver.link(1))
    assert first.decode(packet_a).get_signed()
    # the same packet heard again, on the other link: a replay (HEARTBEAT is then taken, unsigned)
    assert not second.decode(packet_a).get_signed()
    assert second.signing.badsig_count == 1
    command = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    packet = bytearray(command.pack(sender_a))
    assert first.decode(bytearray(packet)).get_signed()
    with pytest.raises(mavlink.MAVError):
        second.decode(bytearray(packet))
    assert second.signing.reject_count == 1
