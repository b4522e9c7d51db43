"""MAVLink 2 message signing on pymavlink's own support, one key and one clock for all links of a process.

pymavlink signs what a ``MAVLink`` object packs while ``signing.sign_outgoing`` is set (SHA-256 of the
key and the packet, cut to 48 bits, with ``signing.link_id`` and ``signing.timestamp``) and, while
``signing.secret_key`` is set, ``decode`` checks every incoming packet and asks
``signing.allow_unsigned_callback`` about the unsigned and the wrongly signed ones; a packet refused
raises ``MAVError`` and bumps ``signing.reject_count``. Here:

- :class:`Signing` is the process's state: the key (or none), the timestamp (10 µs units since
  2015-01-01 UTC; never behind the wall clock, and pushed forward by every genuine packet received, as
  pymavlink does) and the replay table, the newest timestamp of each stream (link id, system,
  component), shared by all links, so a packet heard on one link cannot be replayed on another.
- :class:`LinkSigning` is what one link's ``MAVLink`` objects hold as their ``signing``: its own link
  id and counters, the rest read from the shared :class:`Signing`.
- :class:`VerifyingMAVLink` decodes with one change to pymavlink's ``check_signature``: the signature is
  checked *before* the stream's timestamp is taken. pymavlink records the timestamp first, so one
  forged packet with a far-future timestamp would make every genuine packet of that stream look like a
  replay, and forged stream ids would grow the table without bound; now only packets signed with the
  key reach the table.

While keyed, only :data:`UNSIGNED_ALLOWED` (HEARTBEAT, RADIO_STATUS) is taken unsigned or wrongly
signed (then with ``get_signed()`` False); everything else is dropped, counted by the link and logged a
few times a second at most. Without a key nothing is checked and nothing is signed: pymavlink's plain
behaviour. The key is never logged; ``repr`` shows only whether there is one.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import time
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from flightkit.ratelimit import RepeatLimiter, with_held_count

log = logging.getLogger("flightkit.signing")
logging.getLogger(mavlink.__name__).setLevel(logging.WARNING)  # its INFO line per replayed packet

KEY_BYTES = 32
SIGNATURE_BYTES = 6
SIGNING_EPOCH_S = 1_420_070_400  # 2015-01-01 00:00:00 UTC
TICKS_PER_S = 100_000  # the timestamp counts 10 µs ticks
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


class SigningKeyError(ValueError):
    """A key (or key file) that cannot be used; the message says why and never shows the key."""


def parse_key(text: str) -> bytes:
    """A key written as 64 hex digits (surrounding white space ignored), as bytes; 64 zeros is allowed
    (it means "no key" to SETUP_SIGNING)."""
    digits = text.strip()
    if len(digits) != 2 * KEY_BYTES or any(c not in "0123456789abcdefABCDEF" for c in digits):
        raise SigningKeyError(f"a signing key is {2 * KEY_BYTES} hex digits")
    return bytes.fromhex(digits)


def read_key_file(path: Path) -> bytes:
    """The key in ``path`` (:func:`parse_key`); :class:`SigningKeyError` naming the file when unusable."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not a text file"
        raise SigningKeyError(f"cannot read signing key file {path}: {reason}") from None
    try:
        return parse_key(text)
    except SigningKeyError as exc:
        raise SigningKeyError(f"signing key file {path}: {exc}") from None


def is_no_key(key: bytes) -> bool:
    """True for the all-zero key, which SETUP_SIGNING uses to remove signing."""
    return not any(key)


def wall_timestamp(wall_clock: Callable[[], float] = time.time) -> int:
    """The signing timestamp of the wall clock now (10 µs ticks since 2015-01-01 UTC)."""
    return max(0, int((wall_clock() - SIGNING_EPOCH_S) * TICKS_PER_S))


class Signing:
    """The signing state of one process: key, timestamp and replay table (see the module docstring).

    A stream not heard before may start at most 60 s behind our timestamp (pymavlink's rule, the
    MAVLink spec's); after that each of its packets must be newer than the last.
    """

    def __init__(
        self, key: bytes | None = None, timestamp: int = 0, wall_clock: Callable[[], float] = time.time
    ) -> None:
        self.streams: dict[tuple[int, int, int], int] = {}
        self._key: bytes | None = None
        self._timestamp = 0
        self._wall_clock = wall_clock
        self._reject_log = RepeatLimiter(per_window=1, window_s=10.0)
        self.set_key(key, timestamp)

    def __repr__(self) -> str:
        return f"Signing({'keyed' if self.keyed else 'no key'})"

    @property
    def key(self) -> bytes | None:
        """The secret key; None when not signing."""
        return self._key

    @property
    def keyed(self) -> bool:
        """True while a key is set: outgoing messages are signed, incoming ones checked."""
        return self._key is not None

    def set_key(self, key: bytes | None, timestamp: int = 0) -> None:
        """Sign with ``key`` from now on (None or all zeros: stop signing); the timestamp becomes at
        least ``timestamp``. A new key starts a new replay table (the old streams were signed with
        another key)."""
        if key is not None and len(key) != KEY_BYTES:
            raise SigningKeyError(f"a signing key is {KEY_BYTES} bytes, not {len(key)}")
        self._key = None if key is None or is_no_key(key) else bytes(key)
        self.streams.clear()
        self._timestamp = max(self._timestamp, timestamp)

    @property
    def timestamp(self) -> int:
        """The timestamp the next signed packet carries: never behind the wall clock."""
        return max(self._timestamp, wall_timestamp(self._wall_clock))

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = value

    def link(self, link_id: int) -> LinkSigning:
        """The ``MAVLink.signing`` of one link, signing with ``link_id`` (0…255)."""
        return LinkSigning(self, link_id)

    def signature_matches(self, msgbuf: bytes | bytearray) -> bool:
        """True if the last six bytes of signed packet ``msgbuf`` are its signature under our key."""
        assert self._key is not None
        digest = hashlib.sha256(self._key + bytes(msgbuf[:-SIGNATURE_BYTES])).digest()[:SIGNATURE_BYTES]
        return hmac.compare_digest(digest, bytes(msgbuf[-SIGNATURE_BYTES:]))

    def note_rejected(self, reason: str, msg_id: int, link_id: int) -> None:
        """Log a dropped message: the first of each kind and link, then at most one line per 10 s."""
        held = self._reject_log.admit((reason, msg_id, link_id))
        if held is not None:
            known = mavlink.mavlink_map.get(msg_id)
            msg_type = known.msgname if known is not None else f"message {msg_id}"
            text = f"signing: dropped {reason} {msg_type} on link {link_id}"
            log.warning("%s", with_held_count(text, held))


class LinkSigning(mavlink.MAVLinkSigning):
    """pymavlink's ``MAVLink.signing`` for one link: own link id and counters; key, timestamp and replay
    table are the shared :class:`Signing`'s (read-only here, so pymavlink cannot set them by accident)."""

    def __init__(self, shared: Signing, link_id: int) -> None:
        # no super().__init__(): it would assign the fields that are the shared Signing's here
        if not 0 <= link_id <= 255:
            raise ValueError(f"link id {link_id} is not 0-255")
        self.shared = shared
        self.link_id = link_id
        self.sig_count = self.badsig_count = self.goodsig_count = self.unsigned_count = self.reject_count = 0
        self.failure = ""  # why the signed packet being decoded failed its check ("" if it did not)

    @property  # type: ignore[override]
    def secret_key(self) -> bytes | None:
        return self.shared.key

    @property  # type: ignore[override]
    def sign_outgoing(self) -> bool:
        return self.shared.keyed

    @property  # type: ignore[override]
    def allow_unsigned_callback(self) -> Callable[[mavlink.MAVLink, int], bool] | None:
        return self._allow_unsigned if self.shared.keyed else None

    @property  # type: ignore[override]
    def timestamp(self) -> int:
        return self.shared.timestamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self.shared.timestamp = value

    @property  # type: ignore[override]
    def stream_timestamps(self) -> dict[tuple[int, int, int], int]:
        return self.shared.streams

    def _allow_unsigned(self, mav: mavlink.MAVLink, msg_id: int) -> bool:
        """pymavlink asks this about every unsigned or wrongly signed packet while keyed."""
        reason, self.failure = self.failure or "unsigned", ""
        if msg_id in UNSIGNED_ALLOWED:
            return True
        self.shared.note_rejected(reason, msg_id, self.link_id)
        return False


class VerifyingMAVLink(mavlink.MAVLink):
    """pymavlink's codec with a :class:`LinkSigning`, checking a signature before the stream's timestamp
    (see the module docstring)."""

    def __init__(self, file: object, signing: LinkSigning, srcSystem: int = 0, srcComponent: int = 0) -> None:
        super().__init__(file, srcSystem, srcComponent)
        self.signing: LinkSigning = signing  # type: ignore[assignment]

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        if not self.signing.shared.signature_matches(msgbuf):
            self.signing.failure = "wrongly signed"
            return False
        if not super().check_signature(msgbuf, srcSystem, srcComponent):
            self.signing.failure = "replayed"
            return False
        return True
