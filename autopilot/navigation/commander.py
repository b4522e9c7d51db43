"""The commander: the mode machine, on simulated time; it checks commands and applies what its pure
parts decide.

Its parts: :mod:`.arming` (pre-arm checks, automatic disarm), :mod:`.failsafe` (what to do when
something is lost), :mod:`.battery` (the battery's warning level), :mod:`.geofence` (breaches, and
the paths of missions, repositions and offboard targets against the fence), :mod:`.launch_grid`
(MIS_LAUNCH_GRID), :mod:`.offboard` (setpoint streams), :mod:`.mission_executor`,
:mod:`.land_detector` and :mod:`.maneuvers` (the reference's segments).

The wiring calls :meth:`Commander.update` at 50 Hz with the estimate, the health flags and the
thrust fraction the position controller last commanded, and :meth:`Commander.reference` for the
controllers; MAVLink command handlers call the command methods, which answer a
:class:`~autopilot.navigation.events.CommandOutcome`; :meth:`Commander.pop_events` gives what the
operator should hear. While armed and not :attr:`Commander.motors_engaged` the wiring keeps the
motors at idle (before takeoff, and between touchdown and the automatic disarm).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation import maneuvers, modes, offboard
from autopilot.navigation.arming import AutoDisarm, VehicleHealth, prearm_failures
from autopilot.navigation.battery import BatteryMonitor, BatteryWarning
from autopilot.navigation.config import LandDetectorConfig, NavigationConfig, SafetyConfig
from autopilot.navigation.events import (
    ACCEPTED,
    ArmedChanged,
    CommandOutcome,
    Event,
    HomeSet,
    ModeChanged,
    Result,
    Severity,
    StatusText,
)
from autopilot.navigation.failsafe import FailsafeAction, FailsafeInputs, FailsafeLatches, evaluate
from autopilot.navigation.failure_detector import AttitudeFailure, FailureDetector
from autopilot.navigation.geofence import Braking, Breach, FenceStatus, FenceZones, Geofence, zones_from_items
from autopilot.navigation.land_detector import LandDetector, LandPhase
from autopilot.navigation.launch_grid import PendingLaunch, PendingModeChange
from autopilot.navigation.mission_executor import MissionExecutor, MissionState, item_position_ned
from autopilot.navigation.modes import FlightMode
from autopilot.navigation.offboard import OffboardSetpoint
from autopilot.navigation.reference import MotionLimits, ReferenceQueue, SegmentKind
from autopilot.paramspec import specs_of
from autopilot.topics import EstimatedState, MissionItem, ReferenceHorizon
from flightkit.frames import Vec3, euler_from_quat
from flightkit.home import GeodeticPoint, Home

_SPEED_SPEC = next(s for s in specs_of(NavigationConfig) if s.name == "MPC_XY_CRUISE")
_TAKEOFF_SPEC = next(s for s in specs_of(NavigationConfig) if s.name == "MIS_TAKEOFF_ALT")


class Commander:
    """The vehicle's flight logic (PX4's commander + navigator), free of sockets and wall time."""

    def __init__(self, config: NavigationConfig, land_config: LandDetectorConfig | None = None) -> None:
        self._config = config
        self._safety = SafetyConfig()
        self._fence_items: tuple[MissionItem, ...] = ()
        self.offboard_fence_drops = 0
        """Offboard setpoints dropped because their position is outside the geofence (since start)."""
        self._start(land_config or LandDetectorConfig(), ())

    def _start(self, land_config: LandDetectorConfig, mission: Sequence[MissionItem]) -> None:
        """Every state as at start (disarmed, LOITER, no origin or home, timers, latches and monitors
        new) for the configuration, the fence items and ``mission``."""
        config = self._config
        self._detector = LandDetector(land_config)
        self._events: list[Event] = []
        self._queue = ReferenceQueue()
        self._speed_overrides: dict[str, float] = {}
        self._limits = config.limits()
        self._mission = MissionExecutor(config, self._queue, self._events.append, self._set_limits)
        self._mode = modes.LOITER
        self._armed = False
        self._origin: GeodeticPoint | None = None
        self._home: Home | None = None
        self._home_given = False  # set by DO_SET_HOME to a location: kept at arming and launch
        self._t_s = 0.0
        self._pos: Vec3 = (0.0, 0.0, 0.0)
        self._prearm_reasons: tuple[str, ...] = tuple(
            prearm_failures(VehicleHealth(False, False, False, False), home_set=False)
        )
        self._auto_disarm = AutoDisarm()
        self._failsafes = FailsafeLatches()
        self._guided_climb = False  # a takeoff climb flown in OFFBOARD, not yet announced complete
        self._pending_launch: PendingLaunch | None = None
        self._pending_mode: PendingModeChange | None = None  # COM_MODE_GRID: a commanded change waiting
        self._dt_s = 0.0  # since the previous update
        self._offboard = offboard.OffboardFollower()
        self._offboard_signal = False  # setpoints arrive (COM_OF_LOSS_T, from the health flags)
        self._battery = BatteryMonitor()
        self._fence = Geofence()
        self._fence.config = self._safety.geofence
        self._fence_breach: Breach | None = None
        self._fence_status = FenceStatus()
        self._fence_drop_told = False  # once per stream
        self._failure_detector = FailureDetector()
        if mission:
            self._mission.set_items(list(mission))

    def restart(self) -> None:
        """Simulated time started over (the plant restarted, shared/CONTRACT.md "HIL link"): disarmed if
        armed ("Disarmed (plant restarted)"), then every state as at start; the parameters, the mission
        and the fence items stay (the fence is placed again on the new origin)."""
        was_armed = self._armed
        self._start(self._detector.config, self._mission.items)
        if was_armed:
            self._events.append(ArmedChanged(False))
            self._say(Severity.WARNING, "Disarmed (plant restarted)")

    # ---- configuration and inputs -------------------------------------------------------------

    @property
    def config(self) -> NavigationConfig:
        """The navigation parameters in use."""
        return self._config

    def update_config(self, config: NavigationConfig, land_config: LandDetectorConfig | None = None) -> None:
        """New parameter values; they shape what is planned from now on (a running mission's later legs)."""
        self._config = config
        self._mission.config = config
        if land_config is not None:
            self._detector.config = land_config
        self._refresh_limits()

    def set_safety_config(self, config: SafetyConfig) -> None:
        """New parameter values of the safety checks (battery, geofence, failure detector)."""
        self._safety = config
        self._fence.config = config.geofence

    def set_fence(self, items: Sequence[MissionItem]) -> None:
        """The fence (the items of mission_type FENCE, as the mission server stores them); enforced from
        the next update, placed in the local frame once its origin is known. A list that is no fence
        is ignored, with a warning."""
        self._fence_items = tuple(items)
        self._place_fence()

    def enable_fence(self, enabled: bool) -> CommandOutcome:
        """MAV_CMD_DO_FENCE_ENABLE: enforce the geofence, or stop enforcing it."""
        if enabled != self._fence.enabled:
            self._fence.enabled = enabled
            self._say(Severity.INFO, "Geofence enabled" if enabled else "Geofence disabled")
        return ACCEPTED

    def _place_fence(self) -> None:
        zones = FenceZones()
        if self._origin is not None and self._fence_items:
            try:
                zones = zones_from_items(self._fence_items, self._north_east_m)
            except ValueError as exc:
                self._say(Severity.WARNING, f"Geofence ignored: {exc}")
        self._fence.zones = zones

    def _north_east_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Local north, east (m) of a latitude/longitude (deg)."""
        origin = self._origin
        assert origin is not None
        n, e, _ = origin.ned_of(lat_deg, lon_deg, origin.alt_m)
        return float(n), float(e)

    @property
    def _home_ned(self) -> Vec3:
        """Home in the local frame (the frame's origin before there is a home): the geofence's limits
        are measured from it."""
        return self._home.ned_m if self._home is not None else (0.0, 0.0, 0.0)

    def set_origin(self, origin: GeodeticPoint) -> None:
        """Where the local NED frame's origin is on the earth (the estimator's, :mod:`autopilot.estimation.
        origin`); its altitude may be refined as GPS averages. Home keeps its local position.

        The first origin also gives the first home: horizontally the origin itself (the mean of the
        fixes the vehicle stood still for, better than the estimate's first fix), vertically the
        estimate. Arming sets it again from the estimate, converged by then."""
        self._origin = origin
        if self._home is None:
            self._announce_home(Home.at(origin, (0.0, 0.0, self._pos[2])))
        else:
            self._home = Home.at(origin, self._home.ned_m)
        self._place_fence()

    @property
    def origin(self) -> GeodeticPoint | None:
        """The local frame's origin, or None before :meth:`set_origin`."""
        return self._origin

    @property
    def home(self) -> Home | None:
        """Home, or None before the first origin (:meth:`set_origin`). Set again at arming and at a
        mission launch from the ground (PX4), or by :meth:`set_home`."""
        return self._home

    def set_home(
        self, lat_deg: float | None = None, lon_deg: float = math.nan, alt_m: float = math.nan
    ) -> CommandOutcome:
        """DO_SET_HOME: home here (``lat_deg`` None), or at a location (deg, m AMSL) that arming keeps."""
        if self._origin is None:
            return self._refuse("TEMPORARILY_REJECTED", "Home refused: no position yet")
        if lat_deg is None:
            self._home_given = False
            self._set_home_here()
            return ACCEPTED
        finite = all(math.isfinite(v) for v in (lat_deg, lon_deg, alt_m))
        if not finite or abs(lat_deg) > 90.0 or abs(lon_deg) > 180.0:
            return self._refuse("DENIED", "Home refused: bad position")
        self._home_given = True
        north, east, down = (float(v) for v in self._origin.ned_of(lat_deg, lon_deg, alt_m))
        self._announce_home(Home.at(self._origin, (north, east, down)))
        return ACCEPTED

    def offboard_setpoint(self, sp: OffboardSetpoint) -> None:
        """The newest setpoint of an offboard stream (SET_POSITION_TARGET_*): followed in OFFBOARD from
        the next update on (:mod:`.offboard`), and kept for when OFFBOARD is entered. One whose position
        (free axes: where the vehicle is) is outside the geofence is dropped and counted, and the
        operator is told once per stream."""
        if self._fence.active and any(p is not None for p in sp.pos_ned_m):
            target = tuple(c if p is None else p for p, c in zip(sp.pos_ned_m, self._pos, strict=True))
            outside = self._fence.violation(target, self._home_ned)  # type: ignore[arg-type]
            if outside is not None:
                self.offboard_fence_drops += 1
                if not self._fence_drop_told:
                    self._fence_drop_told = True
                    self._say(
                        Severity.WARNING, f"Offboard: setpoints outside the geofence dropped ({outside[0]})"
                    )
                return
        self._offboard.receive(sp)

    def set_mission(self, items: list[MissionItem]) -> None:
        """A new mission (items 0…n-1); a mission flying now is left for a hold where the vehicle is."""
        if self._mission.state == MissionState.ACTIVE and self._armed and not self._on_ground:
            self._say(Severity.WARNING, "Mission changed: holding")
            self._enter_hold(modes.LOITER)
        self._mission.set_items(items)

    def update(
        self, time_us: int, state: EstimatedState, health: VehicleHealth, thrust_fraction: float
    ) -> None:
        """One 50 Hz step: land detector, failsafes, mode logic, automatic disarm.

        ``thrust_fraction`` is the collective thrust last commanded, as a fraction of the maximum.
        """
        t_s = time_us * 1e-6
        self._dt_s, self._t_s = t_s - self._t_s, t_s
        self._offboard_signal = health.offboard_signal_ok
        p, v = state.pos_ned_m, state.vel_ned_mps
        self._pos = (float(p[0]), float(p[1]), float(p[2]))
        self._battery.update(health.battery_remaining_frac, self._armed, self._safety.battery)
        outside = self._fence.violation(self._pos, self._home_ned)
        self._prearm_reasons = tuple(prearm_failures(
            health, self._home is not None, self._battery.warning, outside[0] if outside else None
        ))
        if not health.offboard_signal_ok:
            self._fence_drop_told = False
        self._check_fence(time_us, state)
        attitude_failure = None
        if self._armed:
            roll, pitch, _ = euler_from_quat(state.quat_wxyz)
            attitude_failure = self._failure_detector.update(t_s, roll, pitch, self._safety.failure_detector)
        home = self._home
        height_m = home.height_above_m(self._pos[2]) if health.ekf_healthy and home is not None else math.nan
        was_landed = self._detector.landed
        landing = self._armed and self._queue.active(t_s).kind == SegmentKind.DESCENT
        self._detector.update(
            time_us, float(v[2]), math.hypot(float(v[0]), float(v[1])), height_m, thrust_fraction, landing
        )
        if not self._armed:
            self._hold_where_estimated(t_s, state)
            return
        if self._pending_launch is not None:
            self._wait_for_launch(t_s, state)
        if was_landed and not self._detector.landed:
            self._auto_disarm.lifted_off()
        elif self._detector.landed and not was_landed:
            self._say(Severity.INFO, "Landing detected")
            self._queue.reset_hold(self._pos, t_s)
            if self._mode == modes.MISSION and not self._mission.executing_landing:
                self._set_mode(modes.LOITER)  # an unplanned touchdown ends the mission run
        self._check_failsafes(health, attitude_failure)
        if not self._armed:
            return
        self._change_mode_when_due(t_s)
        self._run_mode()
        self._check_auto_disarm()
        self._queue.prune(t_s)

    def reference(self, time_us: int, dt_s: float, n: int) -> ReferenceHorizon:
        """The reference at ``time_us`` + k·``dt_s``, k = 0…n, for the position controllers."""
        return self._queue.sample_horizon(time_us, dt_s, n)

    def pop_events(self) -> list[Event]:
        """Events since the last call, oldest first."""
        events, self._events[:] = list(self._events), []
        return events

    # ---- state ---------------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        """True while armed."""
        return self._armed

    @property
    def mode(self) -> FlightMode:
        """(main, sub) in PX4's numbering."""
        return self._mode

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode."""
        return self._mode.custom_mode

    @property
    def ground_contact(self) -> bool:
        """The land detector feels the ground (thrust low, no vertical motion) but has not yet
        confirmed the landing: the vehicle should keep level and stop pushing sideways."""
        return self._armed and self._detector.phase in (LandPhase.GROUND_CONTACT, LandPhase.MAYBE_LANDED)

    @property
    def touchdown(self) -> bool:
        """From the land detector's touchdown (a landing descent meets the ground) or its ground contact
        until the landing is confirmed: the vehicle should keep level, stop pushing sideways and turn
        slowly, or it tips over."""
        return self.ground_contact or (self._armed and self._detector.touchdown)

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE as PX4 reports it: ON_GROUND until the land detector sees lift-off, then
        TAKEOFF (climbing from the ground), IN_AIR or LANDING."""
        if self._detector.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self._taking_off:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        seg = self._queue.active(self._t_s)
        if self._armed and seg.kind == SegmentKind.DESCENT:
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    @property
    def mission_current_seq(self) -> int:
        """Sequence number of the current mission item."""
        return self._mission.current_seq

    @property
    def mission_state(self) -> int:
        """MISSION_STATE value of the mission."""
        return int(self._mission.state)

    @property
    def fence_status(self) -> FenceStatus | None:
        """FENCE_STATUS's content; None while no geofence is active."""
        return self._fence_status if self._fence.active else None

    @property
    def battery_warning(self) -> BatteryWarning:
        """How low the battery is (NONE also while no battery reports)."""
        return self._battery.warning

    @property
    def prearm_ok(self) -> bool:
        """True when arming would be allowed."""
        return not self._prearm_reasons

    @property
    def prearm_reasons(self) -> tuple[str, ...]:
        """Why arming is not allowed (empty when it is)."""
        return self._prearm_reasons

    # ---- commands ------------------------------------------------------------------------------

    def arm(self) -> CommandOutcome:
        """Arm if the pre-arm checks pass; armed in TAKEOFF or MISSION mode, the vehicle launches."""
        if self._armed:
            return ACCEPTED
        if self._prearm_reasons:
            return self._prearm_denied()
        if self._mode == modes.MISSION and not self._mission.items:
            return self._refuse("DENIED", "Arming denied: no mission")
        if self._mode == modes.MISSION and (refused := self._mission_fence_refusal(self._resume_index())):
            return refused
        self._armed = True
        self._events.append(ArmedChanged(True))
        self._say(Severity.INFO, "Armed")
        if not self._home_given:
            self._set_home_here()
        self._detector.reset()
        self._auto_disarm.armed()
        self._failure_detector.reset()
        self._queue.reset_hold(self._pos, self._t_s)
        if self._mode == modes.TAKEOFF:
            self._launch_takeoff(self._config.takeoff_alt_m)
        elif self._mode == modes.MISSION:
            self._launch_mission(self._resume_index())
        elif self._mode in (modes.LAND, modes.RTL):
            self._set_mode(modes.LOITER)
        return ACCEPTED

    def disarm(self, force: bool = False) -> CommandOutcome:
        """Disarm on the ground; in the air only with ``force`` (the vehicle falls)."""
        if not self._armed:
            return ACCEPTED
        landed = self._detector.landed  # also while the motors spin up for a takeoff
        if not (force or landed):
            return self._refuse("TEMPORARILY_REJECTED", "Disarm refused: in air")
        self._disarm("forced" if force and not landed else "commanded")
        return ACCEPTED

    def terminate(self) -> None:
        """Flight termination: motors off now, in the air too ("Disarmed (flight termination)"); the
        failsafe's TERMINATE, and the flight core's answer to frames that keep failing."""
        if self._armed:
            self._disarm("flight termination")

    def takeoff(self, alt_m: float | None) -> CommandOutcome:
        """Climb to ``alt_m`` above home (None or NaN: MIS_TAKEOFF_ALT), then hold (AUTO.LOITER).

        In OFFBOARD the climb is flown without leaving OFFBOARD, which then holds at the top.
        """
        height_m = self._config.takeoff_alt_m if alt_m is None or math.isnan(alt_m) else alt_m
        if not _TAKEOFF_SPEC.accepts(height_m):
            return self._refuse("DENIED", f"Takeoff refused: bad altitude {height_m:g} m")
        if refused := self._launch_refusal("Takeoff"):
            return refused
        self._launch_takeoff(height_m)
        return ACCEPTED

    def land(self) -> CommandOutcome:
        """Land where the vehicle is (AUTO.LAND)."""
        return self.set_mode(*modes.LAND)

    def return_to_launch(self) -> CommandOutcome:
        """Climb to the return altitude, fly home, land (AUTO.RTL)."""
        return self.set_mode(*modes.RTL)

    def set_mode(self, main: int, sub: int) -> CommandOutcome:
        """Switch flight mode (e.g. a DO_SET_MODE decoded by :func:`~.modes.decode_set_mode`).

        With COM_MODE_GRID > 0 a change in the air is accepted now and made at the grid's next instant
        of vehicle time (a failsafe's mode change, a disarm or another command in between replaces it).
        """
        mode = FlightMode(main, sub)
        if mode not in modes.SUPPORTED_MODES:
            return self._refuse("DENIED", f"Mode {mode.name} not supported")
        if mode == self._mode:
            self._pending_mode = None
            return ACCEPTED
        if self._failsafes.estimator and mode != modes.LAND:
            return self._refuse("TEMPORARILY_REJECTED", "Mode refused: EKF failsafe, landing")
        if mode == modes.MISSION and not self._mission.items:
            return self._refuse("DENIED", "Mode refused: no mission")
        if mode in (modes.LAND, modes.RTL) and (not self._armed or self._detector.landed):
            return self._refuse("TEMPORARILY_REJECTED", f"{mode.name} refused: not in air")
        grid_s = self._config.mode_grid_s
        if grid_s > 0.0 and self._armed and not self._on_ground:
            if mode == modes.MISSION and (refused := self._mission_fence_refusal(self._resume_index())):
                return refused
            self._pending_mode = PendingModeChange.on_grid(mode, self._t_s, grid_s)
            return ACCEPTED
        return self._switch_mode(mode)

    def _switch_mode(self, mode: FlightMode) -> CommandOutcome:
        """Make a mode change that passed :meth:`set_mode`'s checks."""
        if not self._armed:
            self._set_mode(mode)
        elif mode == modes.TAKEOFF:
            return self.takeoff(None)
        elif mode == modes.MISSION:
            if self._on_ground and (refused := self._launch_refusal("Mission")):
                return refused
            if refused := self._mission_fence_refusal(self._resume_index()):
                return refused
            self._launch_mission(self._resume_index())
        elif mode == modes.LAND:
            self._enter_land()
        elif mode == modes.RTL:
            self._enter_rtl()
        elif self._on_ground:
            self._set_mode(mode)
        else:
            self._enter_hold(mode)
        return ACCEPTED

    def start_mission(self, first: int = 0) -> CommandOutcome:
        """Fly the mission from item ``first``; arms first if disarmed (as PX4's MISSION_START)."""
        if not self._mission.items:
            return self._refuse("DENIED", "Mission refused: no mission")
        if not 0 <= first < len(self._mission.items):
            return self._refuse("DENIED", f"Mission refused: no item {first}")
        if self._failsafes.estimator:
            return self._refuse("TEMPORARILY_REJECTED", "Mission refused: EKF failsafe")
        if refused := self._mission_fence_refusal(first):
            return refused
        if not self._armed:
            if self._prearm_reasons:
                return self._prearm_denied()
            self._mission.set_current(first)
            self._set_mode(modes.MISSION)
            return self.arm()
        if self._on_ground and (refused := self._launch_refusal("Mission")):
            return refused
        self._launch_mission(first)
        return ACCEPTED

    def set_mission_current(self, seq: int) -> CommandOutcome:
        """Make item ``seq`` current; a mission in flight continues from it."""
        index = next((i for i, item in enumerate(self._mission.items) if item.seq == seq), None)
        if index is None:
            return self._refuse("DENIED", f"No mission item {seq}")
        if self._armed and self._mode == modes.MISSION and self._mission.state == MissionState.ACTIVE:
            self._launch_mission(index)
        else:
            self._mission.set_current(index)
        return ACCEPTED

    def reposition(self, lat_deg: float, lon_deg: float, alt_m: float) -> CommandOutcome:
        """Fly to a point (lat/lon deg, alt m AMSL; NaN keeps the current value) and hold there.

        The vehicle holds in AUTO.LOITER, or stays in OFFBOARD if it is in OFFBOARD.
        """
        if self._origin is None:
            return self._refuse("TEMPORARILY_REJECTED", "Reposition refused: no position yet")
        if not self._armed or self._detector.landed:
            return self._refuse("TEMPORARILY_REJECTED", "Reposition refused: not in air")
        if self._failsafes.estimator:
            return self._refuse("TEMPORARILY_REJECTED", "Reposition refused: EKF failsafe")
        if (math.isfinite(lat_deg) and abs(lat_deg) > 90.0) or (
            math.isfinite(lon_deg) and abs(lon_deg) > 180.0
        ):
            return self._refuse("DENIED", "Reposition refused: bad position")
        if refused := self._reposition_fence_refusal(lat_deg, lon_deg, alt_m):
            return refused
        stop = self._queue.brake(self._t_s, self._limits)
        x, y, z = stop.end_ned
        origin = self._origin
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            x, y, _ = (float(c) for c in origin.ned_of(lat_deg, lon_deg, origin.alt_m))
        if math.isfinite(alt_m):
            z = -(alt_m - origin.alt_m)
        self._queue.extend(maneuvers.goto(stop.end_ned, (x, y, z), stop.end_s, self._limits))
        if self._mode != modes.OFFBOARD:
            self._set_mode(modes.LOITER)
        return ACCEPTED

    def _reposition_fence_refusal(
        self, lat_deg: float, lon_deg: float, alt_m: float
    ) -> CommandOutcome | None:
        """Why a reposition to (lat, lon deg, alt m AMSL; NaN: where the vehicle is) would leave the
        geofence: its target outside, or its straight way there leaving it (from inside; a vehicle
        outside may always head back in)."""
        origin = self._origin
        if not self._fence.active or origin is None:
            return None
        x, y, z = self._pos
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            x, y = self._north_east_m(lat_deg, lon_deg)
        if math.isfinite(alt_m):
            z = -(alt_m - origin.alt_m)
        home = self._home_ned
        start_inside = self._fence.violation(self._pos, home) is None
        hit = self._fence.path_violation([self._pos, (x, y, z)] if start_inside else [(x, y, z)], home)
        if hit is None:
            return None
        return self._refuse("DENIED", f"Reposition refused: the way there leaves the geofence ({hit[1]})")

    def change_speed(self, speed_mps: float) -> CommandOutcome:
        """Horizontal cruise speed (m/s) of legs planned from now on; -1 no change, -2 MPC_XY_CRUISE again."""
        if speed_mps == -1.0:
            return ACCEPTED
        if speed_mps == -2.0:
            self._speed_overrides.pop("speed_xy_mps", None)
        elif _SPEED_SPEC.accepts(speed_mps):
            self._speed_overrides["speed_xy_mps"] = float(speed_mps)
        else:
            return self._refuse("DENIED", f"Speed refused: {speed_mps:g} m/s out of range")
        self._refresh_limits()
        return ACCEPTED

    # ---- internals -----------------------------------------------------------------------------

    @property
    def motors_engaged(self) -> bool:
        """Armed and flying or launching: the position controller drives the motors (armed on the
        ground otherwise, they idle)."""
        return self._armed and not self._on_ground

    @property
    def _taking_off(self) -> bool:
        """Armed with a takeoff climb's reference running."""
        seg = self._queue.active(self._t_s)
        return self._armed and seg.kind == SegmentKind.TAKEOFF and self._t_s < seg.end_s

    @property
    def _on_ground(self) -> bool:
        """Landed and not launching (a takeoff climb counts as leaving the ground before lift-off)."""
        return self._detector.landed and not self._taking_off

    def _say(self, severity: Severity, text: str) -> None:
        self._events.append(StatusText(severity, text))

    @property
    def _home_down_m(self) -> float:
        """Home's local down coordinate (m); the armed vehicle always has a home."""
        return self._home.down_m if self._home is not None else 0.0

    def _set_home_here(self) -> None:
        """Home at the estimated position now (PX4: from the vehicle's own estimate)."""
        assert self._origin is not None
        self._announce_home(Home.at(self._origin, self._pos))

    def _announce_home(self, home: Home) -> None:
        self._home = home
        self._events.append(HomeSet(home))
        self._say(Severity.INFO, "Home position set")

    @staticmethod
    def _refuse(result: Result, reason: str) -> CommandOutcome:
        return CommandOutcome(False, result, reason)

    def _prearm_denied(self) -> CommandOutcome:
        return CommandOutcome(False, "DENIED", "Arming denied: " + "; ".join(self._prearm_reasons))

    def _launch_refusal(self, what: str) -> CommandOutcome | None:
        """Why a launch from the ground (takeoff, mission start) is refused now, or None."""
        if not self._armed:
            return self._refuse("TEMPORARILY_REJECTED", f"{what} refused: not armed")
        if not self._on_ground:
            return self._refuse("TEMPORARILY_REJECTED", f"{what} refused: already in air")
        if self._prearm_reasons:
            return self._refuse("TEMPORARILY_REJECTED", f"{what} refused: {self._prearm_reasons[0]}")
        return None

    def _set_limits(self, limits: MotionLimits) -> None:
        """A mission DO_CHANGE_SPEED was reached: its speeds stay in force."""
        base = self._config.limits()
        for name in ("speed_xy_mps", "speed_up_mps", "speed_down_mps"):
            value = getattr(limits, name)
            if value != getattr(base, name):
                self._speed_overrides[name] = value
            else:
                self._speed_overrides.pop(name, None)
        self._limits = limits

    def _refresh_limits(self) -> None:
        self._limits = dataclasses.replace(self._config.limits(), **self._speed_overrides)
        if self._armed and self._mode == modes.MISSION:
            self._mission.replan_rest(self._limits)

    def _resume_index(self) -> int:
        return 0 if self._mission.state == MissionState.COMPLETE else self._mission.current_index

    def _set_mode(self, mode: FlightMode) -> None:
        self._pending_mode = None  # whatever set the mode now replaces a change waiting for COM_MODE_GRID
        if mode == self._mode:
            return
        if self._mode == modes.MISSION:
            self._mission.pause()
        self._mode = mode
        self._guided_climb = False
        self._offboard.forget()
        self._events.append(ModeChanged(int(mode.main), int(mode.sub), mode.custom_mode))

    def _launch_takeoff(self, height_m: float) -> None:
        """Climb from the ground: in AUTO.TAKEOFF, or in OFFBOARD when the vehicle is in OFFBOARD."""
        self._queue.reset_hold(self._pos, self._t_s)
        climb = maneuvers.takeoff(self._pos, self._home_down_m - height_m, self._t_s, self._limits)
        self._queue.extend(climb)
        if self._mode == modes.OFFBOARD:
            self._guided_climb = True
            if self._offboard_signal:  # the stream's setpoint so far does not undo the climb
                self._offboard.mark_followed()
        else:
            self._set_mode(modes.TAKEOFF)
        self._say(Severity.INFO, f"Takeoff to {height_m:.1f} m")

    def _wait_for_launch(self, t_s: float, state: EstimatedState) -> None:
        """Idle on the ground following the estimate (as disarmed) until the pending launch is due; a
        mode change or a disarm cancels it."""
        pending = self._pending_launch
        assert pending is not None
        if self._mode != modes.MISSION or not self._on_ground:
            self._pending_launch = None
        elif pending.due(t_s):
            self._pending_launch = None
            if not self._home_given:  # home where the climb starts: the same for every start in the cell
                self._set_home_here()
            self._launch_mission(pending.index, on_grid=False)
        else:
            self._hold_where_estimated(t_s, state)

    def _hold_where_estimated(self, t_s: float, state: EstimatedState) -> None:
        """On the ground, not launched: the reference is wherever and however the estimate says it stands."""
        self._queue.reset_hold(self._pos, t_s)
        self._queue.yaw_rad = euler_from_quat(state.quat_wxyz)[2]

    def _launch_mission(self, index: int, on_grid: bool = True) -> None:
        """Fly the mission from item ``index``: from the ground (at the next MIS_LAUNCH_GRID instant while
        ``on_grid``), or after braking in the air."""
        on_ground = self._on_ground
        grid_s = self._config.launch_grid_s
        if on_ground and grid_s > 0.0 and on_grid:
            # MIS_LAUNCH_GRID: idle until the grid's next instant, then plan from where the vehicle is then
            self._pending_launch = PendingLaunch.on_grid(index, self._t_s, grid_s)
            self._set_mode(modes.MISSION)
            self._mission.set_current(index)
            return
        if on_ground:
            self._queue.reset_hold(self._pos, self._t_s)
            start_ned, start_s = self._pos, self._t_s
        else:
            stop = self._queue.brake(self._t_s, self._limits)
            start_ned, start_s = stop.end_ned, stop.end_s
        self._set_mode(modes.MISSION)
        self._mission.set_current(index)
        assert self._origin is not None and self._home is not None  # armed: both known
        self._mission.start(start_s, start_ned, on_ground, self._origin, self._home, self._limits)

    def _enter_hold(self, mode: FlightMode) -> None:
        self._queue.brake(self._t_s, self._limits)
        self._set_mode(mode)

    def _enter_land(self) -> None:
        stop = self._queue.brake(self._t_s, self._limits)
        self._queue.extend(
            maneuvers.land(stop.end_ned, stop.end_s, self._limits, self._config, self._home_down_m)
        )
        self._set_mode(modes.LAND)

    def _enter_rtl(self) -> None:
        stop = self._queue.brake(self._t_s, self._limits)
        self._queue.extend(
            maneuvers.return_to_launch(stop.end_ned, stop.end_s, self._limits, self._config, self._home_ned)
        )
        self._set_mode(modes.RTL)

    def _disarm(self, why: str) -> None:
        self._armed = False
        self._pending_launch = None
        self._pending_mode = None
        self._guided_climb = False
        self._offboard.forget()
        self._mission.pause()
        self._events.append(ArmedChanged(False))
        self._say(Severity.INFO, f"Disarmed ({why})")
        self._queue.reset_hold(self._pos, self._t_s)

    def _check_fence(self, time_us: int, state: EstimatedState) -> None:
        """The geofence on the estimate while armed (GF_PREDICT: also where the vehicle would stop);
        a new breach is counted for FENCE_STATUS."""
        breach = None
        if self._armed and self._fence.active:
            v = state.vel_ned_mps
            lim = self._limits
            braking = Braking(lim.acc_xy_mps2, lim.jerk_xy_mps3, lim.acc_down_mps2, lim.jerk_z_mps3)
            velocity = (float(v[0]), float(v[1]), float(v[2]))
            breach = self._fence.check(self._pos, velocity, self._home_ned, braking)
        status = self._fence_status
        if breach is not None and self._fence_breach is None:
            status = FenceStatus(True, status.breach_count + 1, breach.breach_type, time_us)
        elif breach is None and status.breached:
            status = dataclasses.replace(status, breached=False)
        self._fence_breach, self._fence_status = breach, status

    def _mission_fence_refusal(self, first: int) -> CommandOutcome | None:
        """Why flying the mission from item index ``first`` would leave the geofence, or None."""
        if not self._fence.active or self._origin is None or self._home is None:
            return None
        points: list[Vec3] = [self._pos]
        seqs: list[int] = [-1]
        for item in self._mission.items[first:]:
            for point in self._item_path(item, points[-1]):
                points.append(point)
                seqs.append(item.seq)
        hit = self._fence.path_violation(points, self._home.ned_m)
        if hit is None:
            return None
        leg, what = hit
        if leg == 0:
            return self._refuse("DENIED", f"Mission refused: vehicle outside the geofence ({what})")
        return self._refuse(
            "DENIED", f"Mission refused: the way to item {seqs[leg]} leaves the geofence ({what})"
        )

    def _item_path(self, item: MissionItem, prev: Vec3) -> list[Vec3]:
        """The corners a mission item flies through from ``prev`` (NED m): as the mission executor flies
        them, a takeoff climbs then moves over its point, a landing moves over its point then
        descends, a return climbs to RTL_RETURN_ALT (if lower), flies home and descends."""
        origin, home = self._origin, self._home
        assert origin is not None and home is not None
        command = item.command
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            z = min(prev[2], home.down_m - self._config.return_alt_m)
            return [(prev[0], prev[1], z), (home.north_m, home.east_m, z), home.ned_m]
        if command not in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME,
                           mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND):
            return []
        target = item_position_ned(item, prev, origin, home)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return [(prev[0], prev[1], target[2]), target]
        if command == mavlink.MAV_CMD_NAV_LAND:
            return [(target[0], target[1], prev[2]), (target[0], target[1], home.down_m)]
        return [target]

    def _check_failsafes(self, health: VehicleHealth, attitude_failure: AttitudeFailure | None) -> None:
        """Ask :func:`~.failsafe.evaluate` and apply its steps in order."""
        verdict = evaluate(
            FailsafeInputs(
                health,
                in_air=not self._detector.landed,
                mode=self._mode,
                home_set=self._home is not None,
                offboard_followed=self._offboard.followed is not None,
                guided_climb=self._guided_climb,
                datalink_loss_action=self._config.datalink_loss_action,
                battery_warning=self._battery.warning,
                battery_remaining_frac=self._battery.remaining_frac,
                low_battery_action=self._safety.battery.action,
                fence_breach=None if self._fence_breach is None else str(self._fence_breach),
                fence_action=self._safety.geofence.action,
                attitude_failure=None if attitude_failure is None else str(attitude_failure),
            ),
            self._failsafes,
        )
        self._failsafes = verdict.latches
        if verdict.stop_offboard:
            self._offboard.forget()
        for step in verdict.steps:
            self._say(step.action.severity, step.reason)
            if step.action == FailsafeAction.HOLD:
                self._enter_hold(modes.LOITER)
            elif step.action == FailsafeAction.RETURN and self._mode != modes.RTL:
                self._enter_rtl()
            elif step.action == FailsafeAction.LAND and self._mode != modes.LAND:
                self._enter_land()
            elif step.action == FailsafeAction.TERMINATE:
                self.terminate()

    def _change_mode_when_due(self, t_s: float) -> None:
        """Make the mode change COM_MODE_GRID held back, once its instant has come."""
        pending = self._pending_mode
        if pending is None or not pending.due(t_s):
            return
        self._pending_mode = None
        outcome = self._switch_mode(pending.mode)
        if not outcome.accepted:
            self._say(Severity.WARNING, outcome.reason)

    def _run_mode(self) -> None:
        t_s = self._t_s
        if self._mode == modes.TAKEOFF and t_s >= self._queue.last.end_s:
            self._end_takeoff()
            self._set_mode(modes.LOITER)
        elif self._guided_climb and t_s >= self._queue.last.end_s:
            self._guided_climb = False
            if self._queue.last.kind == SegmentKind.TAKEOFF:  # not replaced by a reposition
                self._end_takeoff()
                if self._offboard.climb_launched and not self._detector.landed:
                    self._offboard.forget()  # at the top of a climb to a setpoint: now fly to it
        elif self._mode == modes.MISSION:
            self._mission.update(t_s, self._pos, self._detector.landed)
            if self._mission.state == MissionState.COMPLETE:
                self._say(Severity.INFO, "Mission complete")
                self._set_mode(modes.LOITER)
        elif self._mode == modes.OFFBOARD:
            self._run_offboard()

    def _run_offboard(self) -> None:
        """OFFBOARD with setpoints arriving: climb from the ground to a setpoint above it, or follow the
        newest setpoint. Without them OFFBOARD holds, and takeoff and reposition commands fly."""
        f = self._offboard
        sp = f.newest
        if not self._armed or self._guided_climb or sp is None or not self._offboard_signal:
            return
        if self._on_ground:
            height_m = sp.climb_height_m(self._home_down_m)
            if height_m is not None and sp != f.followed:  # a failed climb is not retried
                self._launch_takeoff(height_m)
                f.climb_launched = True
            return
        if f.update(self._queue, self._t_s, self._pos, self._limits, self._dt_s):
            self._say(Severity.INFO, "Offboard: following setpoints")

    def _end_takeoff(self) -> None:
        """The takeoff climb's reference has ended: announce whether the vehicle left the ground."""
        if self._detector.landed:
            self._say(Severity.WARNING, "Takeoff failed: still on ground")
            self._queue.reset_hold(self._pos, self._t_s)
        else:
            self._say(Severity.INFO, "Takeoff complete")

    def _check_auto_disarm(self) -> None:
        """Disarm when :class:`~.arming.AutoDisarm` says so (idle on the ground, no launch pending)."""
        c = self._config
        idle = self._on_ground and self._pending_launch is None
        if why := self._auto_disarm.update(self._t_s, idle, c.disarm_land_s, c.disarm_preflight_s):
            self._disarm(why)
