"""MIS_LAUNCH_GRID's launch instant (navigation/launch_grid.py)."""

from __future__ import annotations

import pytest

from autopilot.navigation.launch_grid import PendingLaunch


@pytest.mark.parametrize(
    ("t_s", "launch_s"),
    [(0.0, 1.0), (0.3, 1.0), (0.98, 1.0), (1.0, 2.0), (1.0 - 1e-12, 2.0), (7.5, 8.0)],
)
def test_a_start_anywhere_in_a_cell_launches_at_the_cells_end(t_s: float, launch_s: float) -> None:
    # GIVEN a 1 s grid WHEN a mission is started at t_s THEN it launches at the next whole second
    # (a start on an instant, or within rounding of it, waits the whole cell)
    assert PendingLaunch.on_grid(3, t_s, 1.0) == PendingLaunch(3, launch_s)


def test_the_launch_is_due_from_its_instant_within_rounding() -> None:
    pending = PendingLaunch.on_grid(0, 0.5, 0.2)  # 0.6 s, as floating point has it
    assert not pending.due(0.58)
    assert pending.due(0.6 - 1e-12) and pending.due(0.6) and pending.due(0.62)
