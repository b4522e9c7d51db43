"""MAVLink commands of the flight logic: each decodes a :class:`CommandRequest` and calls the commander.

Altitudes follow PX4: in COMMAND_LONG and in global frames, param7 is AMSL; in the
GLOBAL_RELATIVE_ALT frames of COMMAND_INT it is relative to home. One exception follows ArduPilot's
GUIDED, whose role OFFBOARD plays here: a NAV_TAKEOFF COMMAND_LONG in OFFBOARD gives the height above
home (MAVSDK's ``action.takeoff`` for an autopilot that is not PX4 sends MIS_TAKEOFF_ALT there).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.navigation import modes
from autopilot.navigation.commander import Commander
from autopilot.navigation.events import CommandOutcome
from autopilot.navigation.modes import decode_set_mode
from autopilot.services.commands import CommandRequest, CommandResult, CommandServer
from flightkit.transport import mavlink

FORCE_DISARM_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM that forces a disarm in the air
_RELATIVE_FRAMES = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}


def _result(outcome: CommandOutcome) -> CommandResult:
    if outcome.accepted:
        return CommandResult.accepted()
    if outcome.result == "TEMPORARILY_REJECTED":
        return CommandResult.temporarily_rejected(outcome.reason)
    if outcome.result == "FAILED":
        return CommandResult.failed(outcome.reason)
    return CommandResult.denied(outcome.reason)


class FlightCommands:
    """Handlers binding MAVLink commands to one :class:`Commander`."""

    def __init__(self, commander: Commander) -> None:
        self.commander = commander

    def register(self, server: CommandServer) -> None:
        """Register every flight command with ``server``."""
        table: dict[int, Callable[[CommandRequest], CommandResult]] = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self.arm_disarm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self.takeoff,
            mavlink.MAV_CMD_NAV_LAND: self.land,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: self.return_to_launch,
            mavlink.MAV_CMD_DO_SET_MODE: self.set_mode,
            mavlink.MAV_CMD_MISSION_START: self.mission_start,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: self.set_mission_current,
            mavlink.MAV_CMD_DO_REPOSITION: self.reposition,
            mavlink.MAV_CMD_DO_CHANGE_SPEED: self.change_speed,
            mavlink.MAV_CMD_DO_SET_HOME: self.set_home,
            mavlink.MAV_CMD_DO_FENCE_ENABLE: self.fence_enable,
        }
        for command, handler in table.items():
            server.register(command, handler)

    def _height_above_home_m(self, request: CommandRequest) -> float:
        alt = request.params[6]
        if not math.isfinite(alt) or request.frame in _RELATIVE_FRAMES:
            return alt
        home = self.commander.home
        return alt - home.alt_amsl_m if home is not None else math.nan

    def _alt_amsl_m(self, request: CommandRequest) -> float:
        alt = request.params[6]
        home = self.commander.home
        if math.isfinite(alt) and request.frame in _RELATIVE_FRAMES and home is not None:
            return alt + home.alt_amsl_m
        return alt

    def arm_disarm(self, request: CommandRequest) -> CommandResult:
        """COMPONENT_ARM_DISARM: param1 1 arm / 0 disarm, param2 21196 forces."""
        if request.params[0] == 1.0:
            return _result(self.commander.arm())
        if request.params[0] == 0.0:
            return _result(self.commander.disarm(force=request.params[1] == FORCE_DISARM_MAGIC))
        return CommandResult.denied(f"param1 {request.params[0]} is neither 0 (disarm) nor 1 (arm)")

    def takeoff(self, request: CommandRequest) -> CommandResult:
        """NAV_TAKEOFF: param7 altitude (NaN: MIS_TAKEOFF_ALT); in OFFBOARD a COMMAND_LONG's is above home."""
        guided = request.frame is None and self.commander.mode == modes.OFFBOARD
        height_m = request.params[6] if guided else self._height_above_home_m(request)
        return _result(self.commander.takeoff(None if math.isnan(height_m) else height_m))

    def land(self, request: CommandRequest) -> CommandResult:
        """NAV_LAND where the vehicle is."""
        return _result(self.commander.land())

    def return_to_launch(self, request: CommandRequest) -> CommandResult:
        """NAV_RETURN_TO_LAUNCH."""
        return _result(self.commander.return_to_launch())

    def set_mode(self, request: CommandRequest) -> CommandResult:
        """DO_SET_MODE in PX4's custom-mode encoding (param2 main mode, param3 sub mode)."""
        try:
            mode = decode_set_mode(*request.params[:3])
        except ValueError as exc:
            return CommandResult.denied(str(exc))
        return _result(self.commander.set_mode(mode.main, mode.sub))

    def mission_start(self, request: CommandRequest) -> CommandResult:
        """MISSION_START from item param1 (0 or NaN: the first)."""
        first = request.params[0]
        return _result(self.commander.start_mission(int(first) if math.isfinite(first) else 0))

    def set_mission_current(self, request: CommandRequest) -> CommandResult:
        """DO_SET_MISSION_CURRENT to item param1 (-1: no change); a mission in flight continues from it."""
        seq = request.params[0]
        if seq == -1.0:
            return CommandResult.accepted()
        if not float(seq).is_integer():
            return CommandResult.denied(f"No mission item {seq:g}")
        return _result(self.commander.set_mission_current(int(seq)))

    def reposition(self, request: CommandRequest) -> CommandResult:
        """DO_REPOSITION to param5/6 lat/lon (NaN: here) and param7 altitude."""
        return _result(self.commander.reposition(request.lat_deg, request.lon_deg, self._alt_amsl_m(request)))

    def set_home(self, request: CommandRequest) -> CommandResult:
        """DO_SET_HOME: param1 1 the current position, 0 param5/6/7 lat/lon and altitude."""
        if request.params[0] == 1.0:
            return _result(self.commander.set_home())
        return _result(self.commander.set_home(request.lat_deg, request.lon_deg, self._alt_amsl_m(request)))

    def fence_enable(self, request: CommandRequest) -> CommandResult:
        """DO_FENCE_ENABLE: param1 0 disable, 1 enable, 2 disable the floor only (there is no floor: the
        fence stays enabled)."""
        value = request.params[0]
        if value not in (0.0, 1.0, 2.0):
            return CommandResult.denied(f"param1 {value:g} is not 0 (disable), 1 (enable) or 2 (floor off)")
        return _result(self.commander.enable_fence(value != 0.0))

    def change_speed(self, request: CommandRequest) -> CommandResult:
        """DO_CHANGE_SPEED: param2 horizontal speed (m/s; -1 no change, -2 default)."""
        return _result(self.commander.change_speed(request.params[1]))
