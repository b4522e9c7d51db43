"""Link strings: ``udpout:HOST:PORT``, ``udpin:HOST:PORT`` and plain ``HOST:PORT``.

Every process accepts these on its command line; a malformed one raises :class:`AddressError` with a
message fit to print as the one line a user sees.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from typing import Literal

LinkMode = Literal["udpout", "udpin"]


class AddressError(ValueError):
    """A link string that cannot be used; the message says why."""


@dataclass(frozen=True)
class LinkAddress:
    """A UDP link: ``udpout`` sends to (host, port); ``udpin`` binds (host, port) and answers senders."""

    mode: LinkMode
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


def parse_host_port(text: str) -> tuple[str, int]:
    """Parse ``HOST:PORT`` with a numeric IPv4 host (or ``localhost``) and a port 0…65535."""
    host, sep, port_text = text.rpartition(":")
    if not sep or not host:
        raise AddressError(f"malformed address {text!r}: expected HOST:PORT, e.g. 127.0.0.1:4560")
    if host == "localhost":
        host = "127.0.0.1"
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        raise AddressError(f"malformed address {text!r}: {host!r} is not an IPv4 address") from None
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise AddressError(f"malformed address {text!r}: port {port_text!r} is not a number 0-65535")
    return host, int(port_text)


def parse_link(text: str, default_mode: LinkMode = "udpout") -> LinkAddress:
    """Parse ``udpout:HOST:PORT`` / ``udpin:HOST:PORT`` / ``udp:…`` (= udpin) or ``HOST:PORT``."""
    mode: str = default_mode
    rest = text
    head, sep, tail = text.partition(":")
    if sep and not head.replace(".", "").isdigit() and head != "localhost":
        mode, rest = head, tail
        if mode == "udp":
            mode = "udpin"
        if mode not in ("udpout", "udpin"):
            raise AddressError(f"malformed link {text!r}: scheme {head!r} is not udpout, udpin or udp")
    host, port = parse_host_port(rest)
    return LinkAddress(mode, host, port)  # type: ignore[arg-type]
