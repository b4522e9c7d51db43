"""STATUSTEXT as sent by MAVLink 2: a text longer than the 50-byte field goes out in chunks that share
a non-zero ``id`` and count ``chunk_seq`` from 0; a chunk shorter than 50 bytes ends it."""

from __future__ import annotations

from flightkit.transport import mavlink
from gcs.client.errors import enum_name

STATUSTEXT_BYTES = 50  # the length of STATUSTEXT.text: a chunk this long is continued


def severity_name(severity: int) -> str:
    """``critical``, ``warning``, ... for a MAV_SEVERITY value."""
    return enum_name("MAV_SEVERITY", severity).removeprefix("MAV_SEVERITY_").lower()


def continued(text: mavlink.MAVLink_message) -> bool:
    """Whether more chunks of this STATUSTEXT follow: a chunked text (``id`` not 0) ends with a chunk
    shorter than the field's 50 bytes (pymavlink gives one character per byte)."""
    return text.id != 0 and len(text.text) >= STATUSTEXT_BYTES


def joined_texts(texts: list[mavlink.MAVLink_message]) -> list[tuple[int, str]]:
    """(severity, text) of each STATUSTEXT in ``texts``, in arrival order, the chunks of a long one
    (one non-zero ``id``) joined in ``chunk_seq`` order."""
    entries: list[tuple[int, dict[int, str]]] = []
    chunked: dict[int, dict[int, str]] = {}
    for text in texts:
        if text.id != 0 and text.id in chunked:
            chunked[text.id][text.chunk_seq] = text.text
            continue
        chunks = {text.chunk_seq: text.text}
        if text.id != 0:
            chunked[text.id] = chunks
        entries.append((text.severity, chunks))
    return [(severity, "".join(chunks[k] for k in sorted(chunks))) for severity, chunks in entries]
