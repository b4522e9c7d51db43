"""Where a stack's processes run: the lockstep pair on a CPU of its own, the ground station elsewhere.

In lockstep the plant and the autopilot take turns, so one CPU is all the pair can use, and on one
CPU each hand-over is a plain task switch; across two CPUs every hand-over wakes an idle CPU, which on
a virtual machine costs ~100 µs a time, more than the frame's work (``bench/bench_stack.py``).

Several stacks on one host (a campaign's workers, parallel test runs) each lease a CPU for their pair
(:func:`lease_pair_cpu`): the highest-numbered CPU no other stack holds, so a lone stack gets the last
CPU as it always did. Once every CPU is leased, a further stack runs unpinned and the kernel places it.
"""

from __future__ import annotations

import os

from launcher.leases import Lease


def own_cpus() -> list[int]:
    """The CPUs this process may run on, ascending (empty where affinity is not supported)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def cpu_split(pair_cpu: int | None = None) -> tuple[frozenset[int], frozenset[int]] | None:
    """(the CPU of the lockstep pair, the CPUs of everything else) of this process's CPUs, the pair on
    ``pair_cpu`` (default: the last); None on one CPU or where affinity is not supported."""
    cpus = own_cpus()
    if len(cpus) < 2:
        return None
    pair = cpus[-1] if pair_cpu is None else pair_cpu
    return frozenset({pair}), frozenset(cpus) - {pair}


def lease_pair_cpu() -> tuple[int, Lease] | None:
    """The highest-numbered CPU of this process that no other stack on the host holds, leased to the
    caller; None on one CPU or when every CPU is held."""
    cpus = own_cpus()
    if len(cpus) < 2:
        return None
    for cpu in reversed(cpus):
        lease = Lease.take(f"cpu-{cpu}")
        if lease is not None:
            return cpu, lease
    return None
