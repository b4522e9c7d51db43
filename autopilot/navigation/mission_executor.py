"""Mission execution: the stored items become one chain of reference segments, walked item by item.

At start the remaining items are planned at once (a leg queue with predicted start times), so the
preview horizon looks across corners. An item with a position is reached when its leg has ended
and the estimate is inside the acceptance cylinder (param2 or NAV_ACC_RAD horizontally,
NAV_MC_ALT_RAD vertically); everything after it waits at the corner while the vehicle is late, and
starts the item's hold time after it was reached. NAV_LAND and NAV_RETURN_TO_LAUNCH end the mission
when the land detector reports landed. A takeoff climbs vertically where the vehicle stands, then
flies over the item's latitude/longitude (if given), so the next leg starts on the mission's line. A
mission started on the ground whose first position item is not a takeoff climbs vertically to that
item's altitude first (as PX4 does).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import maneuvers
from autopilot.navigation.config import NavigationConfig
from autopilot.navigation.events import Event, ItemReached, MissionCurrentChanged, Severity, StatusText
from autopilot.navigation.reference import MotionLimits, ReferenceQueue, Segment
from autopilot.topics import MissionItem
from flightkit.frames import Vec3
from flightkit.home import GeodeticPoint, Home


class MissionState(IntEnum):
    """MISSION_STATE (MISSION_CURRENT.mission_state)."""

    NO_MISSION = mavlink.MISSION_STATE_NO_MISSION
    NOT_STARTED = mavlink.MISSION_STATE_NOT_STARTED
    ACTIVE = mavlink.MISSION_STATE_ACTIVE
    PAUSED = mavlink.MISSION_STATE_PAUSED
    COMPLETE = mavlink.MISSION_STATE_COMPLETE


@dataclass
class _Step:
    """One item as planned: its segments, what reaching it means, what follows."""

    index: int
    start_s: float
    end_ned: Vec3
    segments: list[Segment] = field(default_factory=list)
    target_ned: Vec3 | None = None
    acc_rad_m: float = 0.0
    hold_s: float = 0.0
    landing: bool = False
    limits_after: MotionLimits | None = None
    reached_s: float | None = None

    @property
    def motion_end_s(self) -> float:
        return self.segments[-1].end_s if self.segments else self.start_s

    def shift(self, delta_s: float) -> None:
        self.start_s += delta_s
        for seg in self.segments:
            seg.start_s += delta_s


def item_position_ned(item: MissionItem, prev_ned: Vec3, origin: GeodeticPoint, home: Home) -> Vec3:
    """Local NED position of an item (frame origin ``origin``; a relative altitude is above ``home``);
    a NaN latitude/longitude or altitude keeps ``prev_ned``'s."""
    x, y, z = prev_ned
    if math.isfinite(item.lat_deg) and math.isfinite(item.lon_deg):
        x, y, _ = origin.ned_of(item.lat_deg, item.lon_deg, origin.alt_m)
    if math.isfinite(item.alt_m):
        z = home.down_m - item.alt_m if item.alt_relative else -(item.alt_m - origin.alt_m)
    return (float(x), float(y), float(z))


def speed_change_limits(item: MissionItem, limits: MotionLimits, config: NavigationConfig) -> MotionLimits:
    """Limits after a DO_CHANGE_SPEED (param1 type: 0/1 horizontal, 2 climb, 3 descent; param2 m/s,
    -1 no change, -2 back to the parameter's value)."""
    speed_type, speed_mps = item.params[0], item.params[1]
    field_name, default = {
        2.0: ("speed_up_mps", config.speed_up_mps),
        3.0: ("speed_down_mps", config.speed_down_mps),
    }.get(speed_type, ("speed_xy_mps", config.cruise_speed_mps))
    if speed_mps == -2.0:
        speed_mps = default
    if not math.isfinite(speed_mps) or speed_mps <= 0.0:
        return limits
    return dataclasses.replace(limits, **{field_name: speed_mps})


class MissionExecutor:
    """Walks a mission: plans into ``queue``, reports via ``emit``, passes speed changes to ``set_limits``.

    The executor owns the mission's current item (the stored mission is items only; MISSION_CURRENT
    reports this one). It is not persisted: a restarted autopilot starts its mission at item 0.
    """

    def __init__(
        self,
        config: NavigationConfig,
        queue: ReferenceQueue,
        emit: Callable[[Event], None],
        set_limits: Callable[[MotionLimits], None],
    ) -> None:
        self.config = config
        self._queue = queue
        self._emit = emit
        self._set_limits = set_limits
        self.items: tuple[MissionItem, ...] = ()
        self.state = MissionState.NO_MISSION
        self._current = 0
        self._steps: list[_Step] = []
        self._i = 0
        self._origin = GeodeticPoint(0.0, 0.0, 0.0)
        self._home = Home(0.0, 0.0, 0.0)

    @property
    def current_seq(self) -> int:
        """Sequence number of the current item (0 without a mission)."""
        return self.items[self._current].seq if self.items else 0

    @property
    def current_index(self) -> int:
        """Index of the current item in :attr:`items`."""
        return self._current

    @property
    def executing_landing(self) -> bool:
        """True while the current item lands the vehicle (NAV_LAND, NAV_RETURN_TO_LAUNCH)."""
        return self.state == MissionState.ACTIVE and bool(self._steps) and self._steps[self._i].landing

    def set_items(self, items: list[MissionItem]) -> None:
        """Replace the mission; it is not started."""
        self.items = tuple(items)
        self._steps = []
        self._current = 0
        self._set_state(MissionState.NOT_STARTED if items else MissionState.NO_MISSION)

    def set_current(self, index: int) -> None:
        """Make item ``index`` current without starting (a completed mission becomes not started)."""
        changed = index != self._current
        self._current = index
        self._steps = []
        state = MissionState.NOT_STARTED if self.state == MissionState.COMPLETE else self.state
        self._set_state(state, force=changed)

    def pause(self) -> None:
        """Stop executing (the mode left AUTO.MISSION); the current item stays current."""
        self._steps = []
        if self.state == MissionState.ACTIVE:
            self._set_state(MissionState.PAUSED)

    def start(
        self, start_s: float, from_ned: Vec3, on_ground: bool, origin: GeodeticPoint, home: Home,
        limits: MotionLimits,
    ) -> None:
        """Plan from the current item at rest at ``from_ned`` and append the plan to the queue (positions
        around the local frame's ``origin``, relative altitudes above ``home``)."""
        self._origin, self._home = origin, home
        self._steps = self._plan(self._current, start_s, from_ned, on_ground, limits)
        self._i = 0
        self._queue.extend([seg for step in self._steps for seg in step.segments])
        self._set_state(MissionState.ACTIVE, force=True)

    def replan_rest(self, limits: MotionLimits) -> None:
        """Re-plan the items after the current one with ``limits`` (the current leg is kept)."""
        if (
            self.state != MissionState.ACTIVE
            or self._steps[self._i].landing
            or self._i + 1 == len(self._steps)
        ):
            return
        step, rest = self._steps[self._i], self._steps[self._i + 1 :]
        first_new = next((seg for s in rest for seg in s.segments), None)
        if first_new is not None:
            self._queue.drop_from(first_new)
        new = self._plan(rest[0].index, rest[0].start_s, step.end_ned, False, limits)
        self._steps[self._i + 1 :] = new
        self._queue.extend([seg for s in new for seg in s.segments])

    def update(self, t_s: float, pos_ned: Vec3, landed: bool) -> None:
        """Advance through reached items; completes the mission after the last."""
        while self.state == MissionState.ACTIVE:
            step = self._steps[self._i]
            if step.reached_s is None:
                if not self._reached(step, t_s, pos_ned, landed):
                    return
                step.reached_s = t_s
                self._emit(ItemReached(self.items[step.index].seq))
                if step.limits_after is not None:
                    self._set_limits(step.limits_after)
                if step.landing:
                    self._set_state(MissionState.COMPLETE)
                    return
                self._delay_rest(t_s + step.hold_s)
            if t_s < step.reached_s + step.hold_s:
                return
            if self._i + 1 == len(self._steps):
                self._set_state(MissionState.COMPLETE)
                return
            self._i += 1
            self._current = self._steps[self._i].index
            self._emit(MissionCurrentChanged(self.current_seq, self.state))

    def _reached(self, step: _Step, t_s: float, pos_ned: Vec3, landed: bool) -> bool:
        if step.landing:
            return landed and t_s >= step.segments[-1].start_s
        if t_s < step.motion_end_s:
            return False
        target = step.target_ned
        if target is None:
            return True
        if (
            math.hypot(pos_ned[0] - target[0], pos_ned[1] - target[1]) <= step.acc_rad_m
            and abs(pos_ned[2] - target[2]) <= self.config.acceptance_alt_m
        ):
            return True
        self._delay_rest(t_s + step.hold_s)  # the vehicle is late: what follows waits at the corner
        return False

    def _delay_rest(self, earliest_start_s: float) -> None:
        if self._i + 1 < len(self._steps):
            delta_s = earliest_start_s - self._steps[self._i + 1].start_s
            if delta_s > 0.0:
                for step in self._steps[self._i + 1 :]:
                    step.shift(delta_s)

    def _set_state(self, state: MissionState, force: bool = False) -> None:
        if state != self.state or force:
            self.state = state
            self._emit(MissionCurrentChanged(self.current_seq, state))

    def _plan(self, first: int, t_s: float, pos: Vec3, on_ground: bool, limits: MotionLimits) -> list[_Step]:
        """Steps for items ``first``… from rest at ``pos`` at ``t_s``; stops after a landing item."""
        c = self.config
        steps: list[_Step] = []
        climb_needed = on_ground
        for index in range(first, len(self.items)):
            item = self.items[index]
            cmd = item.command
            step = _Step(index, t_s, pos)
            segments: list[Segment] = []
            if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
                limits = speed_change_limits(item, limits, c)
                step.limits_after = limits
            elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
                default_ned = (0.0, 0.0, self._home.down_m - c.takeoff_alt_m)
                down_m = item_position_ned(item, default_ned, self._origin, self._home)[2]
                # a NaN latitude/longitude: climb here
                target = item_position_ned(item, pos, self._origin, self._home)[:2] + (down_m,)
                if climb_needed:  # climb where it stands, then over the item's position (as PX4)
                    segments = maneuvers.takeoff(pos, down_m, t_s, limits)
                    segments += maneuvers.goto(segments[-1].end_ned, target, segments[-1].end_s, limits)
                    climb_needed = False
                else:
                    segments = maneuvers.goto(pos, target, t_s, limits)
                step.target_ned, step.acc_rad_m = target, c.acceptance_radius_m
            elif cmd in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME):
                target = item_position_ned(item, pos, self._origin, self._home)
                if climb_needed:
                    segments = maneuvers.takeoff(pos, target[2], t_s, limits)
                    climb_needed = False
                start = segments[-1] if segments else None
                segments += maneuvers.goto(
                    start.end_ned if start else pos, target, start.end_s if start else t_s, limits
                )
                radius_m = item.params[1] if cmd == mavlink.MAV_CMD_NAV_WAYPOINT else 0.0
                step.target_ned = target
                step.acc_rad_m = radius_m if radius_m > 0.0 else c.acceptance_radius_m
                step.hold_s = max(item.params[0], 0.0) if math.isfinite(item.params[0]) else 0.0
            elif cmd in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH):
                if climb_needed:
                    segments = maneuvers.takeoff(pos, self._home.down_m - c.takeoff_alt_m, t_s, limits)
                here, t0_s = (segments[-1].end_ned, segments[-1].end_s) if segments else (pos, t_s)
                if cmd == mavlink.MAV_CMD_NAV_LAND:
                    above = item_position_ned(item, here, self._origin, self._home)[:2] + (here[2],)
                    leg = maneuvers.goto(here, above, t0_s, limits)
                    descent = maneuvers.land(leg[-1].end_ned, leg[-1].end_s, limits, c, self._home.down_m)
                    segments += leg + descent
                else:
                    segments += maneuvers.return_to_launch(here, t0_s, limits, c, self._home.ned_m)
                step.landing = True
            else:
                self._emit(StatusText(Severity.WARNING, f"Mission item {item.seq}: command {cmd} skipped"))
            step.segments = segments
            if segments:
                pos, t_s = segments[-1].end_ned, segments[-1].end_s
            step.end_ned = pos
            t_s += step.hold_s
            steps.append(step)
            if step.landing:
                break
        return steps
