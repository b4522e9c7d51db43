"""The data-link timeout the links measure (wall clock: a ground station lives in real time).

The action taken on loss (NAV_DLL_ACT), CTRL_TYPE and NAV_ACC_RAD belong to the flight logic:
:class:`autopilot.navigation.config.NavigationConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.paramspec import param


@dataclass
class FailsafeConfig:
    """How long without a ground-station HEARTBEAT counts as a lost link."""

    datalink_loss_timeout_s: float = param(
        "COM_DL_LOSS_T", 5.0, 1.0, 300.0, "s",
        "Wall time without a GCS HEARTBEAT before the data-link failsafe",
    )
