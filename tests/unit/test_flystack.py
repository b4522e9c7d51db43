"""``flystack fly --controller``: a name flies it, ``both`` MPC then PID, ``all`` every registered
controller, and a group ends with one ``gcs report`` over its runs (flights faked: no processes)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

import launcher.__main__ as flystack
from flightkit.controllers import controller_names


@pytest.fixture
def flown(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, ...]]:
    calls: list[tuple[str, ...]] = []

    async def fly_one(run_dir: Path, controller: str, seed: int, args: list[str], sitl: list[str]) -> int:
        calls.append(("fly", controller, str(run_dir)))
        return 0

    async def report(run_dirs: list[Path], out_dir: Path) -> int:
        calls.append(("report", *map(str, run_dirs)))
        return 0

    monkeypatch.setattr(flystack, "fly_one", fly_one)
    monkeypatch.setattr(flystack, "report", report)
    return calls


@pytest.mark.parametrize(
    ("choice", "expected"), [("both", ("mpc", "pid")), ("all", controller_names()), ("pid", ("pid",))]
)
def test_each_choice_flies_its_controllers_in_order_then_reports(
    flown: list[tuple[str, ...]], choice: str, expected: tuple[str, ...]
) -> None:
    assert asyncio.run(flystack.fly(choice, 0, Path("out"), [], [])) == 0
    if len(expected) == 1:
        assert flown == [("fly", expected[0], "out")]  # a single run in the folder itself, no report
        return
    assert flown == [*(("fly", c, f"out/{c}") for c in expected), ("report", *(f"out/{c}" for c in expected))]


def test_every_registered_controller_and_group_is_a_choice(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        flystack.main(["fly", "--help"])
    shown = capsys.readouterr().out
    assert "{" + ",".join([*controller_names(), "both", "all"]) + "}" in shown
