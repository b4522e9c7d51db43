"""Loopback UDP ports for runs: free ones for a moment (tests), leased ones for stacks.

A stack's ports are bound by its child processes a while after they were chosen. Choosing them with
``bind(port 0)`` races between stacks started side by side: the kernel hands out the same ephemeral
range to everyone (the autopilot's own ``udpout`` sockets included), so a port chosen for one stack
may be taken by another before its plant or ground station binds it. :func:`lease_udp_ports` avoids
both: it takes ports outside the kernel's ephemeral range, where ``bind(0)`` never lands, and holds
each with a host-wide :class:`~launcher.leases.Lease` until the stack has stopped.
"""

from __future__ import annotations

import random
import socket
from pathlib import Path

from launcher.leases import Lease

EPHEMERAL_RANGE_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")
LOWEST_PORT, HIGHEST_PORT = 10000, 65535
"""Where leased ports come from: above the well-known and registered ports the project uses (4560,
14540, 14550), outside the ephemeral range."""


def free_udp_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """``count`` distinct UDP ports that are free on ``host`` right now (held open while choosing).

    Free only now: for a stack, whose processes bind later, use :func:`lease_udp_ports`.
    """
    sockets = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((host, 0))
            sockets.append(s)
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def _ephemeral_range() -> tuple[int, int]:
    """The kernel's ephemeral port range (Linux's default where it cannot be read)."""
    try:
        low, high = (int(v) for v in EPHEMERAL_RANGE_FILE.read_text().split())
    except (OSError, ValueError):
        return 32768, 60999
    return low, high


def lease_range() -> range:
    """The larger stretch of ports between LOWEST_PORT and HIGHEST_PORT outside the ephemeral range."""
    low, high = _ephemeral_range()
    below = range(LOWEST_PORT, max(LOWEST_PORT, low))
    above = range(max(LOWEST_PORT, high + 1), HIGHEST_PORT + 1)
    return max(below, above, key=len)


def _bindable(port: int, host: str) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def lease_udp_ports(count: int, host: str = "127.0.0.1") -> tuple[list[int], list[Lease]]:
    """``count`` UDP ports free on ``host`` and leased to the caller; release the leases once every
    process that binds them has exited. OSError if none are left."""
    ports = lease_range()
    start = random.randrange(len(ports))  # stacks started together look in different places
    taken: list[int] = []
    leases: list[Lease] = []
    for i in range(len(ports)):
        port = ports[(start + i) % len(ports)]
        lease = Lease.take(f"udp-{port}")
        if lease is None:
            continue
        if not _bindable(port, host):  # held by something that is not a stack
            lease.release()
            continue
        taken.append(port)
        leases.append(lease)
        if len(taken) == count:
            return taken, leases
    for lease in leases:
        lease.release()
    raise OSError(f"no {count} free UDP ports left in {ports.start}-{ports.stop - 1}")
