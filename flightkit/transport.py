"""Asyncio MAVLink 2 over UDP on pymavlink's codec.

One :class:`MavlinkUdp` is one UDP socket speaking MAVLink 2 (common dialect):

- ``udpout:HOST:PORT`` binds its own ephemeral local socket and sends to HOST:PORT; whoever answers
  is heard, replies still go to HOST:PORT.
- ``udpin:HOST:PORT`` binds HOST:PORT and sends to whoever spoke last (nothing before that).

Every datagram is decoded on its own and may hold several packets: garbage, bad-CRC or truncated
datagrams are dropped and counted in :attr:`MavlinkUdp.stats`, never raised. A send with nobody
listening (ICMP port unreachable) is not an error. ``accept_sender`` (optional) is asked about every
datagram's source address before it is decoded: one it refuses is counted and changes nothing (not
``last_sender``, not a ``udpin`` peer). With a keyed :class:`~flightkit.signing.Signing` the link
signs what it sends and drops, packet by packet, what signing refuses (counted apart from malformed
datagrams); only a datagram with at least one message taken makes its sender ``last_sender``.
Encoding helpers come from pymavlink: ``link.mav.heartbeat_send(...)`` sends at once, or, inside
``with link.batch():``, together with the block's other packets in as few datagrams as
:data:`MAX_DATAGRAM_BYTES` allows.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import os
import socket
from collections.abc import Callable, Iterator
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from flightkit.addresses import AddressError, LinkAddress  # noqa: E402
from flightkit.mavfields import fit_float32  # noqa: E402
from flightkit.signing import Signing, VerifyingMAVLink  # noqa: E402

Address = tuple[str, int]
MessageHandler = Callable[[mavlink.MAVLink_message, "MavlinkUdp"], None]

MAX_DATAGRAM_BYTES = 1400
"""A batch of packets is cut into datagrams of at most this size, so each fits one Ethernet frame."""


@dataclass
class LinkStats:
    """Counters of one link since it opened."""

    datagrams_received: int = 0
    messages_received: int = 0
    messages_sent: int = 0
    malformed_dropped: int = 0
    signing_rejected: int = 0  # well-formed packets refused by signing (unsigned, wrongly signed, replayed)
    foreign_dropped: int = 0  # datagrams from a source address ``accept_sender`` refused
    send_errors: int = 0

    @property
    def drop_rate(self) -> float:
        """Fraction (0…1) of received datagrams that were malformed."""
        return self.malformed_dropped / self.datagrams_received if self.datagrams_received else 0.0


class MavlinkUdp(asyncio.DatagramProtocol):
    """A MAVLink 2 endpoint on one UDP socket; see the module docstring for the two modes."""

    def __init__(
        self,
        address: LinkAddress,
        system_id: int,
        component_id: int,
        on_message: MessageHandler | None,
        signing: Signing | None = None,
        link_id: int = 0,
        accept_sender: Callable[[Address], bool] | None = None,
    ) -> None:
        self.address = address
        self.stats = LinkStats()
        self.on_message = on_message
        self.signing = (signing or Signing()).link(link_id)
        self.mav = VerifyingMAVLink(self, self.signing, srcSystem=system_id, srcComponent=component_id)
        self._decoder = VerifyingMAVLink(None, self.signing)
        self._accept_sender = accept_sender
        self._transport: asyncio.DatagramTransport | None = None
        self._queue: asyncio.Queue[mavlink.MAVLink_message] | None = None
        self.peer: tuple[str, int] | None = (
            (address.host, address.port) if address.mode == "udpout" else None
        )
        self.last_sender: tuple[str, int] | None = None
        self._batch: list[bytes] | None = None
        self._batch_bytes = 0

    @classmethod
    async def open(
        cls,
        address: LinkAddress,
        system_id: int = 255,
        component_id: int = 190,
        on_message: MessageHandler | None = None,
        *,
        signing: Signing | None = None,
        link_id: int = 0,
        accept_sender: Callable[[Address], bool] | None = None,
    ) -> MavlinkUdp:
        """Open the socket. Without ``on_message`` received messages queue up for :meth:`recv`.

        ``signing`` (shared by links that sign with one key; none: never signed) signs with ``link_id``.
        Raises :class:`AddressError` when the local address cannot be bound (for example in use).
        """
        loop = asyncio.get_running_loop()
        if address.mode == "udpin":
            local = (address.host, address.port)
        else:
            local = ("127.0.0.1" if address.host.startswith("127.") else "0.0.0.0", 0)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:  # bound here, not by the event loop: uvloop's bind error carries no errno to explain it
            sock.bind(local)
        except OSError as exc:
            sock.close()
            reason = "port in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise AddressError(f"cannot bind {local[0]}:{local[1]} for {address}: {reason}") from None
        sock.setblocking(False)
        _, protocol = await loop.create_datagram_endpoint(
            lambda: cls(address, system_id, component_id, on_message, signing, link_id, accept_sender),
            sock=sock,
        )
        if on_message is None:
            protocol._queue = asyncio.Queue()
        return protocol

    @property
    def local_port(self) -> int:
        """The UDP port this endpoint is bound to."""
        assert self._transport is not None
        return self._transport.get_extra_info("sockname")[1]

    def connection_made(self, transport: asyncio.BaseTransport) -> None:  # noqa: D102
        self._transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Address) -> None:  # noqa: D102
        self.stats.datagrams_received += 1
        if self._accept_sender is not None and not self._accept_sender(addr):
            self.stats.foreign_dropped += 1
            return
        messages = self._decode(data)
        if messages is None:
            self.stats.malformed_dropped += 1
            return
        if not messages:
            return  # every packet refused by signing
        self.last_sender = addr
        if self.address.mode == "udpin":
            self.peer = addr
        for msg in messages:
            self.stats.messages_received += 1
            if self.on_message is not None:
                self.on_message(msg, self)
            elif self._queue is not None:
                self._queue.put_nowait(msg)

    def error_received(self, exc: Exception) -> None:  # noqa: D102
        self.stats.send_errors += 1  # ICMP refused: nobody listening yet, not an error

    def _decode(self, data: bytes) -> list[mavlink.MAVLink_message] | None:
        """Decode one datagram: its messages, without those signing refused (counted); None if any
        part of it is malformed (it is then dropped whole).

        A datagram holds whole packets, so it is cut at each packet's length field and every packet
        goes straight to pymavlink's ``decode`` (CRC, signature, payload), not byte by byte through
        its stream parser.
        """
        if not data:
            return None
        messages = []
        decode = self._decoder.decode
        signing = self.signing
        start, size = 0, len(data)
        while start < size:
            end = _packet_end(data, start)
            if end is None:
                return None
            rejected = signing.reject_count
            try:
                messages.append(decode(bytearray(data[start:end])))
            except mavlink.MAVError:
                if signing.reject_count == rejected:
                    return None
                self.stats.signing_rejected += 1  # well formed, refused by signing: the others still count
            start = end
        return messages

    def write(self, buf: bytes) -> None:
        """Send one encoded packet to the peer (pymavlink calls this from ``mav.send``).

        Inside :meth:`batch` the packet is held and goes out with the block's others.
        """
        if self._transport is None or self.peer is None:
            return
        self.stats.messages_sent += 1
        if self._batch is None:
            self._transport.sendto(bytes(buf), self.peer)
            return
        if self._batch_bytes + len(buf) > MAX_DATAGRAM_BYTES:
            self._flush()
        self._batch.append(bytes(buf))
        self._batch_bytes += len(buf)

    @contextlib.contextmanager
    def batch(self) -> Iterator[None]:
        """Hold the packets written in the block and send them together at its end (nestable)."""
        if self._batch is not None:
            yield
            return
        self._batch, self._batch_bytes = [], 0
        try:
            yield
        finally:
            self._flush()
            self._batch = None

    def _flush(self) -> None:
        if self._batch and self._transport is not None and self.peer is not None:
            self._transport.sendto(b"".join(self._batch), self.peer)
        self._batch, self._batch_bytes = [], 0

    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Encode and send a message built by ``link.mav.<name>_encode(...)``; a float field beyond
        float32's range goes out as ±inf (:func:`~flightkit.mavfields.fit_float32`), not as an error."""
        try:
            self.mav.send(msg)
        except OverflowError:  # nothing was sent: pymavlink packs before it writes
            fit_float32(msg)
            self.mav.send(msg)

    async def recv(self, timeout_s: float | None = None) -> mavlink.MAVLink_message:
        """Next received message (only when opened without ``on_message``); TimeoutError on timeout."""
        assert self._queue is not None, "recv() needs a link opened without on_message"
        async with asyncio.timeout(timeout_s):  # not wait_for: on 3.11 it can swallow an outer cancellation
            return await self._queue.get()

    def close(self) -> None:
        """Close the socket."""
        if self._transport is not None:
            self._transport.close()
            self._transport = None


def _packet_end(data: bytes, start: int) -> int | None:
    """Where the MAVLink 1 or 2 packet starting at ``data[start]`` ends; None if it cannot be one."""
    marker = data[start]
    if marker == mavlink.PROTOCOL_MARKER_V2:
        if start + 3 > len(data) or data[start + 2] & ~mavlink.MAVLINK_IFLAG_SIGNED:
            return None
        signature = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if data[start + 2] else 0
        end = start + mavlink.HEADER_LEN_V2 + data[start + 1] + 2 + signature
    elif marker == mavlink.PROTOCOL_MARKER_V1 and start + 2 <= len(data):
        end = start + mavlink.HEADER_LEN_V1 + data[start + 1] + 2
    else:
        return None
    return end if end <= len(data) else None


__all__ = ["MAX_DATAGRAM_BYTES", "AddressError", "LinkStats", "MavlinkUdp", "mavlink"]
