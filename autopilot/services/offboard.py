"""Offboard setpoint streams: SET_POSITION_TARGET_LOCAL_NED and SET_POSITION_TARGET_GLOBAL_INT.

Each message becomes an :class:`~autopilot.navigation.offboard.OffboardSetpoint` in the local frame
(NED m around the local origin) for the commander, which follows it in OFFBOARD. Frames, as the MAV_FRAME
definitions describe them (PX4 takes only LOCAL_NED and BODY_NED):

- LOCAL_NED: around the local origin (LOCAL_POSITION_NED's frame); LOCAL_OFFSET_NED: positions
  around the vehicle;
- BODY_NED: velocities turned by the vehicle's heading (positions around the origin), BODY_OFFSET_NED:
  positions around the vehicle turned by the heading, and velocities turned by it (a horizontal axis
  left free next to one that is set counts as 0 before turning);
- GLOBAL and GLOBAL_INT (altitude AMSL), GLOBAL_RELATIVE_ALT and GLOBAL_RELATIVE_ALT_INT (above
  home): latitude/longitude, NED velocities.

``type_mask`` bits choose what is set, per axis. Acceleration and force fields are not followed; a
message that sets nothing else, or comes in another frame, is dropped, counted and named once in a
STATUSTEXT. Setpoints count as arriving until none came for COM_OF_LOSS_T (wall clock, as the data
link's timeout: a ground station streams in real time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.navigation.commander import Commander
from autopilot.navigation.offboard import Axes, OffboardSetpoint
from autopilot.paramspec import param
from autopilot.services.links import LinkSet
from autopilot.services.statustext import StatusText
from autopilot.topics import EstimatedState
from flightkit.frames import euler_from_quat
from flightkit.home import GeodeticPoint, Home
from flightkit.transport import MavlinkUdp, mavlink

_POS_BITS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE,
)
_VEL_BITS = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE,
)
_LOCAL_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
_GLOBAL_FRAMES = (  # the spec's GLOBAL / GLOBAL_RELATIVE_ALT, and their deprecated _INT synonyms
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)
_RELATIVE_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


@dataclass
class OffboardConfig:
    """How long without a setpoint counts as a lost offboard stream."""

    loss_timeout_s: float = param(
        "COM_OF_LOSS_T", 1.0, 0.1, 60.0, "s",
        "Wall time without an offboard setpoint before OFFBOARD stops following and holds",
    )


def _set(values: tuple[float, float, float], mask: int, bits: tuple[int, int, int]) -> Axes:
    """The values the mask does not ignore; None for the others (and for NaN or infinite values)."""
    return tuple(  # type: ignore[return-value]
        None if mask & bit or not math.isfinite(v) else float(v) for v, bit in zip(values, bits, strict=True)
    )


def _turned(axes: Axes, yaw_rad: float) -> Axes:
    """Body-frame horizontal components turned by the heading into NED; one of the two left free
    counts as 0 (forward alone means no sideways motion)."""
    x, y, z = axes
    if x is None and y is None:
        return axes
    x, y = x or 0.0, y or 0.0
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * x - s * y, s * x + c * y, z)


def _around(axes: Axes, origin_ned: tuple[float, float, float]) -> Axes:
    return tuple(None if v is None else v + o for v, o in zip(axes, origin_ned, strict=True))  # type: ignore[return-value]


def _heading(mask: int, yaw: float, yaw_rate: float) -> tuple[float | None, float | None]:
    yaw_ignored = mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE or not math.isfinite(yaw)
    yaw_rad = None if yaw_ignored else float(yaw)
    rate_ignored = mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE or not math.isfinite(yaw_rate)
    return yaw_rad, None if rate_ignored else float(yaw_rate)


def local_setpoint(
    msg: mavlink.MAVLink_set_position_target_local_ned_message, state: EstimatedState
) -> OffboardSetpoint | str:
    """The setpoint of a SET_POSITION_TARGET_LOCAL_NED, or why it cannot be followed."""
    frame, mask = msg.coordinate_frame, msg.type_mask
    if frame not in _LOCAL_FRAMES:
        return f"frame {frame} not supported"
    pos = _set((msg.x, msg.y, msg.z), mask, _POS_BITS)
    vel = _set((msg.vx, msg.vy, msg.vz), mask, _VEL_BITS)
    here = tuple(float(v) for v in state.pos_ned_m)
    yaw_now = euler_from_quat(state.quat_wxyz)[2]
    if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        vel = _turned(vel, yaw_now)
    if frame == mavlink.MAV_FRAME_BODY_OFFSET_NED:
        pos = _turned(pos, yaw_now)
    if frame in (mavlink.MAV_FRAME_LOCAL_OFFSET_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        pos = _around(pos, here)  # type: ignore[arg-type]
    return OffboardSetpoint(pos, vel, *_heading(mask, msg.yaw, msg.yaw_rate))


def global_setpoint(
    msg: mavlink.MAVLink_set_position_target_global_int_message, origin: GeodeticPoint | None,
    home: Home | None,
) -> OffboardSetpoint | str:
    """The setpoint of a SET_POSITION_TARGET_GLOBAL_INT (around the local frame's ``origin``, relative
    altitudes above ``home``), or why it cannot be followed."""
    frame, mask = msg.coordinate_frame, msg.type_mask
    if frame not in _GLOBAL_FRAMES:
        return f"frame {frame} not supported"
    if origin is None or home is None:
        return "no home position"
    lat_deg, lon_deg = msg.lat_int * 1e-7, msg.lon_int * 1e-7
    north, east, down = (float(v) for v in origin.ned_of(lat_deg, lon_deg, msg.alt))
    if frame in _RELATIVE_FRAMES:
        down = home.down_m - msg.alt
    horizontal_ignored = mask & (_POS_BITS[0] | _POS_BITS[1])
    pos = _set(
        (math.nan, math.nan, down) if horizontal_ignored else (north, east, down),
        mask, _POS_BITS,
    )
    vel = _set((msg.vx, msg.vy, msg.vz), mask, _VEL_BITS)
    return OffboardSetpoint(pos, vel, *_heading(mask, msg.yaw, msg.yaw_rate))


class OffboardServer:
    """Feeds a :class:`Commander` the setpoints of the ground links, and says whether they still arrive."""

    def __init__(
        self,
        links: LinkSet,
        text: StatusText,
        commander: Commander,
        estimate: Callable[[], EstimatedState],
        loss_timeout_s: Callable[[], float],
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.text = text
        self.commander = commander
        self.estimate = estimate
        self.loss_timeout_s = loss_timeout_s
        self.wall_clock = wall_clock
        self.followed = 0
        """Setpoints handed to the commander."""
        self.dropped = 0
        """Setpoints that could not be followed (frame, nothing to follow, no home)."""
        self._heard_s = -math.inf
        self._reasons_said: set[str] = set()
        links.subscribe("SET_POSITION_TARGET_LOCAL_NED", self._on_local)
        links.subscribe("SET_POSITION_TARGET_GLOBAL_INT", self._on_global)

    def signal_ok(self) -> bool:
        """True while setpoints arrive (the last less than COM_OF_LOSS_T ago, wall clock)."""
        return self.wall_clock() - self._heard_s < self.loss_timeout_s()

    def _on_local(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        self._take(local_setpoint(msg, self.estimate()), link)

    def _on_global(self, msg: mavlink.MAVLink_message, link: MavlinkUdp) -> None:
        self._take(global_setpoint(msg, self.commander.origin, self.commander.home), link)

    def _take(self, sp: OffboardSetpoint | str, link: MavlinkUdp) -> None:
        if isinstance(sp, OffboardSetpoint) and sp.empty:
            sp = "acceleration/force only"
        if isinstance(sp, str):
            self.dropped += 1
            if sp not in self._reasons_said:
                self._reasons_said.add(sp)
                self.text.warning(f"Offboard setpoint ignored: {sp}", link)
            return
        self.followed += 1
        self._heard_s = self.wall_clock()
        self.commander.offboard_setpoint(sp)
