"""How ``sitl``, ``autopilot`` and ``gcs`` run their asyncio main coroutine.

On uvloop (libuv): its event loop and UDP transports are compiled, so each datagram of the 250 Hz
lockstep costs less CPU than on asyncio's selector loop, which is written in Python.

One BLAS thread per process: their matrices are tiny (16×16 at most), so BLAS worker threads only
add hand-overs, and on a shared machine they wait for a core (``fuse_gps`` took 20–29 ms under load
with the default thread count, 0.16 ms with one).
"""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any, TypeVar

import uvloop
from threadpoolctl import threadpool_limits

T = TypeVar("T")


def run(main: Coroutine[Any, Any, T]) -> T:
    """Run ``main`` to its end (as :func:`asyncio.run`) on a uvloop event loop, with every loaded BLAS
    library on one thread."""
    threadpool_limits(limits=1)
    with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
        return runner.run(main)
