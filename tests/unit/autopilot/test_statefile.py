"""DebouncedSave: the newest data written a while after the last change, once, off the loop."""

from __future__ import annotations

import asyncio
import json
import stat
from pathlib import Path

from autopilot.services.statefile import DebouncedSave, save_json


def test_a_burst_of_changes_is_written_once_with_the_newest_data(tmp_path: Path) -> None:
    data = {"n": 0}
    results: list[str | None] = []

    async def scenario() -> DebouncedSave:
        saver = DebouncedSave(tmp_path / "s.json", "state", lambda: dict(data), results.append, 0.05, 0.2)
        for n in range(1, 101):
            data["n"] = n
            saver.schedule()
        assert saver.pending and saver.writes == 0  # nothing written yet: the loop was not held up
        await asyncio.sleep(0.3)
        return saver

    saver = asyncio.run(scenario())
    assert saver.writes == 1 and results == [None] and not saver.pending
    assert json.loads((tmp_path / "s.json").read_text()) == {"n": 100}
    saver.close()


def test_changes_that_keep_coming_are_still_written_by_the_max_delay(tmp_path: Path) -> None:
    async def scenario() -> int:
        saver = DebouncedSave(tmp_path / "s.json", "state", lambda: {}, lambda error: None, 0.05, 0.2)
        for _ in range(40):  # a change every 10 ms for 0.4 s
            saver.schedule()
            await asyncio.sleep(0.01)
        writes = saver.writes
        saver.flush()
        saver.close()
        return writes

    assert asyncio.run(scenario()) >= 1


def test_flush_writes_what_is_pending_at_once(tmp_path: Path) -> None:
    async def scenario() -> None:
        saver = DebouncedSave(tmp_path / "s.json", "state", lambda: {"k": 1}, lambda error: None, 10.0, 10.0)
        saver.schedule()
        assert saver.flush() is None and saver.writes == 1
        saver.close()

    asyncio.run(scenario())
    assert json.loads((tmp_path / "s.json").read_text()) == {"k": 1}


def test_a_private_file_is_created_private(tmp_path: Path) -> None:
    path = tmp_path / "secret.json"
    (tmp_path / "secret.json.tmp").write_text("left by a crash")
    (tmp_path / "secret.json.tmp").chmod(0o644)
    assert save_json(path, {"k": "v"}, "secret", mode=0o600) is None
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
