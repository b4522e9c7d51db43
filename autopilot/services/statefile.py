"""The autopilot's state on disk (parameters, mission, signing key): JSON written so a crash never leaves
half a file, and, for state that changes in bursts, written off the event loop.

:func:`save_json` writes at once (temp file, fsync, rename). A :class:`DebouncedSave` writes the newest
data of one file ``delay_s`` after the last change, as PX4's parameter autosave does, but never more
than ``max_delay_s`` after the first unsaved one, on a worker thread of its own, so a flood of changes
costs the 250 Hz loop nothing but a dict copy, and writes stay in order.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

logger = logging.getLogger(__name__)

SAVE_DELAY_S = 0.3
SAVE_MAX_DELAY_S = 1.0


def save_json(path: Path, data: object, what: str, sort_keys: bool = False, mode: int = 0o644) -> str | None:
    """Write ``data`` to ``path`` atomically (temp file, fsync, rename) with permissions ``mode``; None
    when saved, else the STATUSTEXT that says ``what`` was not (the error is also logged). Never raises."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
        with open(fd, "w") as f:
            os.fchmod(f.fileno(), mode)  # a temp file left by a crash keeps its old mode otherwise
            json.dump(data, f, indent=1, sort_keys=sort_keys)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        logger.error("cannot save %s to %s: %s", what, path, exc)
        return f"{what} not saved ({exc.strerror or exc}): lost at restart"
    return None


class DebouncedSave:
    """Saves ``snapshot()`` to ``path`` a while after :meth:`schedule` (see the module docstring).

    ``on_result(error)`` runs on the loop after each write: None when saved, else the STATUSTEXT of
    :func:`save_json`. Outside a running event loop (tools, tests) :meth:`schedule` writes at once.
    """

    def __init__(
        self,
        path: Path,
        what: str,
        snapshot: Callable[[], object],
        on_result: Callable[[str | None], None],
        delay_s: float = SAVE_DELAY_S,
        max_delay_s: float = SAVE_MAX_DELAY_S,
        sort_keys: bool = False,
        mode: int = 0o644,
    ) -> None:
        self.path = path
        self.what = what
        self.delay_s = delay_s
        self.max_delay_s = max_delay_s
        self.writes = 0  # files written (or tried), for tests and the exit log
        self._snapshot = snapshot
        self._on_result = on_result
        self._sort_keys = sort_keys
        self._mode = mode
        self._executor: ThreadPoolExecutor | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._first_change_s: float | None = None  # loop time of the oldest unsaved change
        self._writing: asyncio.Future[str | None] | None = None

    @property
    def pending(self) -> bool:
        """True while a change is not on disk yet."""
        return self._first_change_s is not None or self._writing is not None

    def schedule(self) -> None:
        """The data changed: save it ``delay_s`` from now (sooner if changes keep coming)."""
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            self._on_result(self._write(self._snapshot()))
            return
        now_s = loop.time()
        if self._first_change_s is None:
            self._first_change_s = now_s
        if self._timer is not None:
            self._timer.cancel()
        due_s = min(now_s + self.delay_s, self._first_change_s + self.max_delay_s)
        self._timer = loop.call_at(due_s, self._start_write)

    def flush(self) -> str | None:
        """Write now, blocking until every write is done (at exit); None or why it failed."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self._first_change_s is None and self._writing is None:
            return None
        self._first_change_s = None
        data = self._snapshot()
        error = self._submit(data).result()  # after any write under way: the same single thread
        self._on_result(error)
        return error

    def close(self) -> None:
        """Stop the worker thread (after :meth:`flush`)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    def _start_write(self) -> None:
        self._timer = None
        if self._writing is not None:  # one write at a time: the next starts when this one is done
            return
        self._first_change_s = None
        loop = asyncio.get_running_loop()
        self._writing = asyncio.wrap_future(self._submit(self._snapshot()), loop=loop)
        self._writing.add_done_callback(self._written)

    def _written(self, done: asyncio.Future[str | None]) -> None:
        self._writing = None
        if not done.cancelled():
            self._on_result(done.result())
        if self._first_change_s is not None and self._timer is None:  # changed while writing
            self._start_write()

    def _submit(self, data: object) -> Future[str | None]:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"save-{self.path.name}")
        return self._executor.submit(self._write, data)

    def _write(self, data: object) -> str | None:
        self.writes += 1
        return save_json(self.path, data, self.what, self._sort_keys, self._mode)
