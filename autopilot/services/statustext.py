"""STATUSTEXT: short human-readable events for ground stations (MAVLink 2 chunked form).

A text of at most 50 bytes (UTF-8) goes out as one message with ``id`` 0. A longer one is split into
50-byte chunks that share a non-zero ``id`` and count ``chunk_seq`` from 0; a chunk shorter than 50
bytes (NUL-padded on the wire) marks the end, so a text whose length is a multiple of 50 gets an
empty closing chunk. Chunks are cut at 50 bytes exactly, as PX4 cuts them, even inside a UTF-8
character: a shorter chunk would end the text early. Every text is also logged.

Refusals (:meth:`StatusText.refused`: a command or parameter refused, a save that failed) are what a
sender can repeat at will, so each text (per link) goes out at most three times a second; the next one
that goes out says how many were held back meanwhile (``flightkit.ratelimit``), and so does the log.
"""

from __future__ import annotations

import logging

from autopilot.services.links import LinkSet
from flightkit.ratelimit import RepeatLimiter, with_held_count
from flightkit.transport import MavlinkUdp, mavlink

logger = logging.getLogger(__name__)

CHUNK_BYTES = 50
_LOG_LEVEL = {  # MAV_SEVERITY -> logging level
    mavlink.MAV_SEVERITY_EMERGENCY: logging.CRITICAL,
    mavlink.MAV_SEVERITY_ALERT: logging.CRITICAL,
    mavlink.MAV_SEVERITY_CRITICAL: logging.CRITICAL,
    mavlink.MAV_SEVERITY_ERROR: logging.ERROR,
    mavlink.MAV_SEVERITY_WARNING: logging.WARNING,
    mavlink.MAV_SEVERITY_NOTICE: logging.INFO,
    mavlink.MAV_SEVERITY_INFO: logging.INFO,
    mavlink.MAV_SEVERITY_DEBUG: logging.DEBUG,
}


def split_text(text: str) -> list[bytes]:
    """``text`` as UTF-8 in chunks of 50 bytes (the last shorter).

    One chunk if it fits; otherwise the chunks, plus an empty one if the last is exactly 50 bytes.
    """
    data = text.encode("utf-8")
    if len(data) <= CHUNK_BYTES:
        return [data]
    chunks = [data[i : i + CHUNK_BYTES] for i in range(0, len(data), CHUNK_BYTES)]
    if len(chunks[-1]) == CHUNK_BYTES:
        chunks.append(b"")
    return chunks


class StatusText:
    """Sends STATUSTEXT on a :class:`LinkSet` (broadcast, or one link)."""

    def __init__(self, links: LinkSet, repeats: RepeatLimiter | None = None) -> None:
        self._links = links
        self._last_id = 0
        self.repeats = repeats or RepeatLimiter()

    def send(self, severity: int, text: str, link: MavlinkUdp | None = None) -> None:
        """Send ``text`` with MAV_SEVERITY ``severity`` to every link, or only to ``link``."""
        logger.log(_LOG_LEVEL.get(severity, logging.INFO), "STATUSTEXT: %s", text)
        chunks = split_text(text)
        text_id = 0
        if len(chunks) > 1:
            self._last_id = self._last_id % 0xFFFF + 1  # 1…65535; 0 means "single chunk"
            text_id = self._last_id
        for seq, chunk in enumerate(chunks):
            msg = mavlink.MAVLink_statustext_message(severity, chunk, text_id, seq)
            if link is None:
                self._links.send(msg)
            else:
                self._links.reply(link, msg)

    def warning(self, text: str, link: MavlinkUdp | None = None) -> None:
        """Send ``text`` as MAV_SEVERITY_WARNING."""
        self.send(mavlink.MAV_SEVERITY_WARNING, text, link)

    def info(self, text: str, link: MavlinkUdp | None = None) -> None:
        """Send ``text`` as MAV_SEVERITY_INFO."""
        self.send(mavlink.MAV_SEVERITY_INFO, text, link)

    def refused(
        self, text: str, link: MavlinkUdp | None = None, severity: int = mavlink.MAV_SEVERITY_WARNING
    ) -> None:
        """Send a refusal (or failure) ``text`` unless the same one went out too often just now."""
        held = self.repeats.admit((text, link))
        if held is not None:
            self.send(severity, with_held_count(text, held), link)
