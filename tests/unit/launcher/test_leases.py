"""Stacks started side by side on one host never share a port or the CPU of their lockstep pair."""

from __future__ import annotations

import multiprocessing
import socket

from launcher.cpus import lease_pair_cpu, own_cpus
from launcher.leases import Lease
from launcher.ports import _ephemeral_range, lease_udp_ports


def _lease_in_child(name: str, answer: multiprocessing.Queue) -> None:  # type: ignore[type-arg]
    answer.put(Lease.take(name) is not None)


def test_a_lease_held_here_is_refused_to_another_process_and_free_once_released() -> None:
    lease = Lease.take("test-resource")
    assert lease is not None
    ctx = multiprocessing.get_context("spawn")
    answer = ctx.Queue()
    child = ctx.Process(target=_lease_in_child, args=("test-resource", answer))
    child.start()
    child.join(30)
    assert answer.get(timeout=5) is False
    lease.release()
    child = ctx.Process(target=_lease_in_child, args=("test-resource", answer))
    child.start()
    child.join(30)
    assert answer.get(timeout=5) is True


def test_leased_ports_are_distinct_bindable_and_outside_the_ephemeral_range() -> None:
    held = [lease_udp_ports(3) for _ in range(20)]
    ports = [p for ports, _ in held for p in ports]
    assert len(set(ports)) == len(ports)
    low, high = _ephemeral_range()
    assert not any(low <= p <= high for p in ports)  # bind(0) never hands these out
    for port in ports[:3]:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", port))
    for _, leases in held:
        for lease in leases:
            lease.release()


def test_each_stack_gets_a_cpu_of_its_own_the_last_first_then_none() -> None:
    cpus = own_cpus()
    leased = []
    while (got := lease_pair_cpu()) is not None:
        leased.append(got)
    taken = [cpu for cpu, _ in leased]
    # every CPU that no other process on the host holds right now, highest first
    assert taken == sorted(taken, reverse=True) and set(taken) <= set(cpus)
    if len(cpus) > 1 and taken:
        assert lease_pair_cpu() is None  # more stacks than CPUs: the next one runs unpinned
    for _, lease in leased:
        lease.release()
