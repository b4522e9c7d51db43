"""What the links measure and whom they hear: the data-link timeout (wall clock: a ground station lives
in real time) and ArduPilot's SYSID_MYGCS / SYSID_ENFORCE pair.

The action taken on loss (NAV_DLL_ACT), CTRL_TYPE and NAV_ACC_RAD belong to the flight logic:
:class:`autopilot.navigation.config.NavigationConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.paramspec import param


@dataclass
class FailsafeConfig:
    """How long without a ground-station HEARTBEAT counts as a lost link, and which station counts."""

    datalink_loss_timeout_s: float = param(
        "COM_DL_LOSS_T", 5.0, 1.0, 300.0, "s",
        "Wall time without a GCS HEARTBEAT before the data-link failsafe",
    )
    gcs_sysid: int = param(
        "SYSID_MYGCS", 255, 1, 255, "",
        "System id of the ground station that commands the vehicle when SYSID_ENFORCE is 1",
        is_int=True,
    )
    enforce_gcs_sysid: int = param(
        "SYSID_ENFORCE", 0, 0, 1, "",
        "1: hear only SYSID_MYGCS (and this system): no other can command or hold off the link failsafe",
        is_int=True,
    )
