"""The square flight in one process: the real plant and the real flight core, frame by frame, no sockets.

The plant is :class:`sitl.plant.Plant` (RK4 physics at 1 kHz, motors, wind, every sensor with its
seeded noise, the HIL encoding); the autopilot is :class:`autopilot.flight.FlightCore` (EKF,
commander, the position controller ``CTRL_TYPE`` chooses, the inner loop). Each IMU frame's packets
are decoded with pymavlink and turned into samples by :mod:`autopilot.hil_samples`, as the HIL link
does; the frame's motor commands drive the plant for the next IMU period (lockstep).

The mission is the one ``gcs fly-square`` uploads (:func:`gcs.square.square_mission`), read as the
vehicle's mission server reads its items, and started at the vehicle time ``gcs fly-square`` starts
it (:data:`gcs.flight.DEFAULT_START_AT_S`) once the pre-arm checks pass; the vehicle finds its
origin and home from its own GPS fixes and estimate, as on the full stack.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.app import CONFIG_CLASSES
from autopilot.flight import FlightCore
from autopilot.hil_samples import SensorFrame, gnss_fix, sensor_frame
from autopilot.paramspec import specs_of
from autopilot.services.mission_items import item_from_message
from autopilot.topics import GnssFix, MissionItem
from flightkit.airframe import load_airframe
from flightkit.home import Home
from flightkit.simclock import USEC_PER_S
from flightkit.transport import mavlink
from gcs.flight import DEFAULT_START_AT_S
from gcs.square import PHASES, square_mission
from sitl.plant import Plant, PlantConfig

POSITION_RATE_HZ = 50
"""How often the record samples the flight (the position controller's rate)."""


@dataclass(frozen=True)
class SquareFlight:
    """What to fly: the square of ``gcs fly-square`` and the plant's seed."""

    side_m: float = 10.0
    alt_m: float = 5.0
    speed_mps: float = 2.0
    seed: int = 0
    start_at_s: float = DEFAULT_START_AT_S  # vehicle time (simulated) at which the mission starts
    max_sim_s: float = 120.0  # give up (simulated time) if the vehicle has not landed and disarmed by then


@dataclass
class FlightRecord:
    """The flight at 50 Hz (NED m, simulated s) and, if asked for, every IMU frame's samples."""

    time_s: list[float] = field(default_factory=list)
    truth_pos_ned_m: list[np.ndarray] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)  # the mission phase (gcs.square.PHASES), "" when disarmed
    frames: list[tuple[GnssFix | None, SensorFrame]] = field(default_factory=list)
    completed: bool = False  # the mission was flown, and the vehicle landed and disarmed

    def array(self, name: str) -> np.ndarray:
        """One series as an array."""
        return np.asarray(getattr(self, name))


def flight_core(**params: float) -> FlightCore:
    """A flight core with every autopilot parameter at its default but ``params`` (by name)."""
    values = {spec.name: spec.default for cls in CONFIG_CLASSES for spec in specs_of(cls)}
    unknown = set(params) - set(values)
    if unknown:
        raise ValueError(f"unknown autopilot parameters: {', '.join(sorted(unknown))}")
    return FlightCore(values | params, load_airframe())


def fly_square(
    core: FlightCore, flight: SquareFlight = SquareFlight(), *, keep_frames: bool = False
) -> FlightRecord:
    """Fly ``flight`` with ``core`` (new, not yet run) on a plant of the nominal airframe."""
    plant = Plant(PlantConfig(load_airframe(), seed=flight.seed))
    home = plant.config.home
    commander = core.commander
    commander.set_mission(_square_items(flight, Home(home.lat_deg, home.lon_deg, home.alt_m)))
    decoder = mavlink.MAVLink(None)
    record = FlightRecord()
    period_us = USEC_PER_S // POSITION_RATE_HZ
    next_sample_us = 0
    started = False
    motors = (0.0, 0.0, 0.0, 0.0)
    while plant.time_s < flight.max_sim_s:
        gps: GnssFix | None = None
        for packet in plant.frame():
            msg = decoder.decode(bytearray(packet))
            kind = msg.get_type()
            if kind == "HIL_GPS":
                gps = gnss_fix(msg)
                core.on_gps(gps)
            elif kind == "HIL_SENSOR" and (frame := sensor_frame(msg)) is not None:
                motors, _armed = core.on_imu_frame(frame.imu, frame.baro, frame.mag)
                if keep_frames:
                    record.frames.append((gps, frame))
        t_us = plant.time_us
        if t_us >= next_sample_us:
            next_sample_us += period_us
            if not started and t_us >= flight.start_at_s * USEC_PER_S and commander.prearm_ok:
                started = commander.start_mission(0).accepted
            elif started and not commander.armed:
                record.completed = True
                break
            _sample(record, t_us, plant, core, started)
        plant.advance(motors)
    return record


def _square_items(flight: SquareFlight, home: Home) -> list[MissionItem]:
    """The square mission as the vehicle stores it (uploaded items read by the mission server's rules)."""
    items = square_mission(home, flight.side_m, flight.alt_m, flight.speed_mps)
    return [
        item_from_message(
            mavlink.MAVLink_mission_item_int_message(
                1, 1, seq, it.frame, it.command, 0, int(it.autocontinue), *it.params, it.x, it.y, it.z,
                mavlink.MAV_MISSION_TYPE_MISSION,
            )
        )
        for seq, it in enumerate(items)
    ]


def _sample(record: FlightRecord, t_us: int, plant: Plant, core: FlightCore, started: bool) -> None:
    commander = core.commander
    record.time_s.append(t_us / USEC_PER_S)
    record.truth_pos_ned_m.append(np.array(plant.state.pos_ned_m))
    seq = commander.mission_current_seq
    record.phase.append(PHASES[seq] if started and commander.armed and 0 <= seq < len(PHASES) else "")
