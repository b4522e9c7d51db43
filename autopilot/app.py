"""The autopilot process: the flight core on the HIL link, the MAVLink services on the GCS/API links.

Everything runs in one asyncio loop. Control, estimation and telemetry are driven by the plant's
frames (simulated time); the ground-station heartbeat, the data-link timeout and the offboard
stream's timeout use the wall clock, as a ground station lives in real time.

A restarted plant (its time went back, :class:`autopilot.hil.HilLink`) restarts the flight core
(:meth:`~autopilot.flight.FlightCore.restart`), the telemetry schedules and the relayed truth; a frame
that failed reaches the ground stations as a critical STATUSTEXT, held back with a count when it
repeats (:meth:`~autopilot.services.statustext.StatusText.refused`).
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
from collections.abc import Mapping
from pathlib import Path

from autopilot.command_handlers import FlightCommands
from autopilot.control.inner_loop import Motors
from autopilot.control.registry import CONTROL_CONFIGS
from autopilot.estimation.config import EkfConfig
from autopilot.failure_injection import FailureCommands, FailureInjectionConfig, SensorFailures
from autopilot.flight import FlightCore
from autopilot.hil import HilLink
from autopilot.navigation.config import CONFIG_CLASSES as NAVIGATION_CONFIGS
from autopilot.navigation.events import (
    ArmedChanged,
    Event,
    FrameFailed,
    HomeSet,
    ItemReached,
    MissionCurrentChanged,
    ModeChanged,
)
from autopilot.navigation.events import StatusText as StatusEvent
from autopilot.paramspec import specs_of
from autopilot.services.commands import CommandServer
from autopilot.services.failsafe_config import FailsafeConfig
from autopilot.services.identity import autopilot_version_message
from autopilot.services.links import LinkSet
from autopilot.services.mission_items import MissionType
from autopilot.services.mission_protocol import MissionServer
from autopilot.services.mission_store import MissionStore
from autopilot.services.offboard import OffboardConfig, OffboardServer
from autopilot.services.params import ParamServer, ParamStore
from autopilot.services.signing import SigningService
from autopilot.services.statustext import StatusText
from autopilot.services.streams import StreamScheduler
from autopilot.telemetry import Telemetry
from autopilot.topics import BaroSample, BatterySample, GnssFix, ImuSample, MagSample
from flightkit.airframe import load_airframe
from flightkit.cli import READY_MARKER
from flightkit.controllers import controller_info
from flightkit.param_file import ParamFileError
from flightkit.transport import mavlink

log = logging.getLogger("autopilot")

CONFIG_CLASSES = (
    *NAVIGATION_CONFIGS, *CONTROL_CONFIGS, EkfConfig, FailsafeConfig, OffboardConfig, FailureInjectionConfig
)
"""Every config dataclass whose fields are parameters, in the order the parameter list shows them."""

HEARTBEAT_PERIOD_S = 1.0


class Autopilot:
    """One vehicle: services, flight core and the links between them."""

    def __init__(self, opts: argparse.Namespace, links: LinkSet) -> None:
        self.links = links
        self.text = StatusText(links)
        specs = [spec for cls in CONFIG_CLASSES for spec in specs_of(cls)]
        self.params = ParamStore(specs, opts.state_dir)
        self._set_from_file(opts.params, opts.param_values)
        self.params.set("CTRL_TYPE", controller_info(opts.controller).ctrl_type)
        self.param_server = ParamServer(links, self.params, self.text)
        self.core = FlightCore(self.params.values(), load_airframe())
        self.commander = self.core.commander
        self.signing = SigningService(
            links, self.text, opts.state_dir, opts.signing_key, armed=lambda: self.commander.armed
        )
        self.missions = MissionStore(opts.state_dir)
        self.mission_server = MissionServer(links, self.missions, self.commander, self.text)
        self.commands = CommandServer(links, self.text)
        self.offboard = OffboardServer(
            links, self.text, self.commander, estimate=lambda: self.core.record.estimate.state,
            loss_timeout_s=lambda: self.params.get("COM_OF_LOSS_T"),
        )
        self.streams = StreamScheduler(links)
        self.telemetry = Telemetry(self.core, links)
        self.sensor_failures = SensorFailures()
        self.plant: HilLink | None = None
        """The HIL link, once :func:`run` has opened it (motor failures are forwarded over it)."""
        self._wire(opts)

    def _set_from_file(self, path: Path | None, values: Mapping[str, float]) -> None:
        """Set the values of ``--params FILE``; ParamFileError names the first one the vehicle refuses."""
        for name, value in values.items():
            reason = self.params.refusal(name, value)
            if reason is not None:
                raise ParamFileError(f"{path}: {reason}")
            self.params.set(name, value)
        if values:
            log.info("%d parameters set from %s", len(values), path)

    def _wire(self, opts: argparse.Namespace) -> None:
        FlightCommands(self.commander).register(self.commands)
        FailureCommands(
            lambda: self.params.get("SYS_FAILURE_EN") == 1, self.sensor_failures,
            lambda *failure: self.plant is not None and self.plant.forward_motor_failure(*failure), self.text,
        ).register(self.commands)
        self.telemetry.register(self.streams)
        self.streams.add(
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, self.mission_server.mission_current_message, 1.0
        )
        self.streams.add(
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            lambda: autopilot_version_message(self.param_server.encoding),
        )
        self.streams.register_commands(self.commands)
        self.params.add_listener(lambda name, value: self.core.apply_parameters(self.params.values(), name))
        self.params.add_listener(self._on_link_parameter)
        self._apply_gcs_sysid()
        self.missions.add_listener(MissionType.MISSION, lambda items: self.commander.set_mission(list(items)))
        self.commander.set_mission(list(self.missions.items(MissionType.MISSION)))
        self.missions.add_listener(MissionType.FENCE, self.commander.set_fence)
        self.commander.set_fence(self.missions.items(MissionType.FENCE))
        self.core.on_events = self._on_events

    def _on_link_parameter(self, name: str, value: float) -> None:
        if name in ("SYSID_ENFORCE", "SYSID_MYGCS"):
            self._apply_gcs_sysid()

    def _apply_gcs_sysid(self) -> None:
        """SYSID_ENFORCE = 1: the links hear only SYSID_MYGCS (and this system)."""
        enforced = self.params.get("SYSID_ENFORCE") == 1
        self.links.gcs_sysid = int(self.params.get("SYSID_MYGCS")) if enforced else None

    def _on_events(self, events: list[Event]) -> None:
        for event in events:
            if isinstance(event, StatusEvent):
                self.text.send(int(event.severity), event.text)
                log.info("%s", event.text)
            elif isinstance(event, FrameFailed):
                self.text.refused(event.text, severity=mavlink.MAV_SEVERITY_CRITICAL)
            elif isinstance(event, ItemReached):
                self.mission_server.item_reached(event.seq)
            elif isinstance(event, MissionCurrentChanged):
                self.mission_server.report_progress()
            elif isinstance(event, ModeChanged | ArmedChanged):
                self.send_heartbeat()
                self.mission_server.report_progress()  # mission_mode follows the flight mode
                log.info("%s", event)
            elif isinstance(event, HomeSet):
                self.send_home_position()

    def send_home_position(self) -> None:
        """HOME_POSITION at once (it also streams at 0.5 Hz): ground stations see each new home."""
        home = self.telemetry.home_position()
        if home is not None:
            self.links.send(home)
            log.info(
                "home %.7f, %.7f, %.2f m AMSL at local NED %.2f, %.2f, %.2f m",
                home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3, home.x, home.y, home.z,
            )

    def on_truth(self, msg: mavlink.MAVLink_hil_state_quaternion_message) -> None:
        """Keep the plant's truth for the relay stream."""
        self.telemetry.truth = msg

    # -- hil.FrameHandler ----------------------------------------------------------------------------

    def on_gps(self, fix: GnssFix) -> None:
        """A GPS fix for the flight core (unless an injected failure keeps it)."""
        if (kept := self.sensor_failures.gps(fix)) is not None:
            self.core.on_gps(kept)

    def on_imu_frame(
        self, imu: ImuSample, baro: BaroSample | None, mag: MagSample | None
    ) -> tuple[Motors, bool]:
        """The flight core's frame, with the link state as it is now and its sensors through the
        injected failures."""
        core, f = self.core, self.sensor_failures
        core.set_link_state(gcs_link_ok=self.gcs_link_ok(), offboard_signal_ok=self.offboard.signal_ok())
        return core.on_imu_frame(f.imu(imu), f.baro(baro), f.mag(mag))

    def on_battery(self, battery: BatterySample) -> None:
        """The plant's pack for the flight core."""
        self.core.on_battery(battery)

    def on_frame_answered(self, time_us: int) -> None:
        """The telemetry streams due now."""
        self.streams.tick(time_us)

    def on_plant_restart(self) -> None:
        """The plant started over: the flight core, the telemetry schedules and the relayed truth too."""
        self.core.restart(self.params.values())
        self.streams.restart()
        self.telemetry.truth = None

    def gcs_link_ok(self) -> bool:
        """True until a ground station that was heard falls silent for COM_DL_LOSS_T (wall clock)."""
        age_s = self.links.gcs_heartbeat_age_s()
        return age_s == float("inf") or age_s < self.params.get("COM_DL_LOSS_T")

    def send_heartbeat(self) -> None:
        """HEARTBEAT: quadrotor, generic autopilot with PX4's custom-mode encoding."""
        commander = self.commander
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if commander.armed:
            base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if commander.armed else mavlink.MAV_STATE_STANDBY
        self.links.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, base_mode,
                commander.custom_mode, status, 3,
            )
        )

    async def heartbeat_loop(self) -> None:
        """1 Hz wall-clock HEARTBEAT to every ground-station link."""
        while True:
            self.send_heartbeat()
            await asyncio.sleep(HEARTBEAT_PERIOD_S)


async def run(opts: argparse.Namespace) -> None:
    """Run the autopilot until SIGINT or SIGTERM."""
    links = await LinkSet.open([*opts.gcs, *opts.api], system_id=opts.sysid, component_id=1)
    app = Autopilot(opts, links)
    hil = HilLink(opts.sim, opts.sysid, app, app.on_truth)
    await hil.open()
    app.plant = hil
    heartbeat = asyncio.create_task(app.heartbeat_loop())
    signing_saves = asyncio.create_task(app.signing.run())
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    log.info(
        "%s sim %s:%d, links %s, controller %s, %d parameters", READY_MARKER, opts.sim.host, opts.sim.port,
        " ".join(str(a) for a in [*opts.gcs, *opts.api]), app.core.record.controller, len(app.params),
    )
    try:
        await stop.wait()
    finally:
        heartbeat.cancel()
        signing_saves.cancel()
        hil.close()
        links.close()
        app.params.flush()
        app.signing.close()
        stats = links.stats
        foreign_hil = hil.link.stats.foreign_dropped if hil.link is not None else 0
        log.info(
            "stopped at sim time %.2f s: %d frames, %d repeated, %d malformed datagrams dropped, "
            "%d messages refused by signing, %d from other systems (SYSID_ENFORCE), %d HIL datagrams "
            "not from the plant, %d plant restarts, %d frames failed, %d telemetry messages not sent",
            max(hil.time_us, 0) * 1e-6, hil.frames_run, hil.frames_repeated, stats.malformed_dropped,
            stats.signing_rejected, links.foreign_dropped, foreign_hil, hil.plant_restarts,
            app.core.record.frame_errors, app.streams.builder_errors,
        )
