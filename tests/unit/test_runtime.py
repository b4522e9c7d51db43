"""flightkit.runtime.run: the programs' main coroutine runs on uvloop with one BLAS thread."""

from __future__ import annotations

import asyncio

import numpy as np
import uvloop
from threadpoolctl import threadpool_info, threadpool_limits

from flightkit import runtime


def test_the_main_coroutine_runs_on_uvloop_with_one_blas_thread_and_returns_its_result() -> None:
    async def main() -> tuple[bool, list[int], float]:
        loop_is_uv = isinstance(asyncio.get_running_loop(), uvloop.Loop)
        threads = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
        return loop_is_uv, threads, float(np.ones((16, 16)).dot(np.ones(16)).sum())

    with threadpool_limits(limits=2):  # as a process starts (the default: one thread per CPU)
        loop_is_uv, threads, total = runtime.run(main())
    assert loop_is_uv
    assert threads and all(n == 1 for n in threads)
    assert total == 256.0
