"""The failsafes: what the vehicle must do now that something it relies on is lost, as a pure function.

:func:`evaluate` reads the health flags, the facts of the flight (in the air, mode, home, offboard
stream) and what was already latched, and answers the steps to take, in order, each an action and
the text the operator hears. It changes nothing: the commander calls it at every 50 Hz update and
applies the steps (:meth:`~autopilot.navigation.commander.Commander.update`).

- **Estimator or sensors lost** in the air: land where the vehicle is; latched until healthy again
  (while latched, the commander refuses every mode but LAND).
- **Offboard setpoints lost** (none for COM_OF_LOSS_T) while a setpoint is followed: stop following;
  in the air, or during a climb to a setpoint, brake and hold.
- **GCS link lost** in the air: NAV_DLL_ACT (hold, return, land or just a warning); a return without
  home lands; during an estimator landing, or landing already, it only warns. Latched until the link
  is back.
- **Battery** low, critical or emergency (:mod:`.battery`) in the air: each level once, as it is
  reached; COM_LOW_BAT_ACT says what (:func:`_battery_step`): low always only warns; a return
  without home, during an estimator landing or while landing lands or warns instead.

- **Attitude failure** (:mod:`.failure_detector`: roll or pitch beyond FD_FAIL_R / FD_FAIL_P for
  their trigger times) while armed, on the ground too: terminate (motors off), before anything else.
- **Geofence** breached (:mod:`.geofence`: the estimate, or where the vehicle would stop, outside) in
  the air: GF_ACTION (warn, hold, return, terminate, land, or nothing); latched until back inside, so
  a vehicle that holds inside after a predicted breach is not asked again; a hold or return during an
  estimator landing or while landing only warns, a return without home lands; terminate always.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import Enum

from autopilot.navigation import modes
from autopilot.navigation.arming import VehicleHealth
from autopilot.navigation.battery import BatteryWarning, LowBatteryAction
from autopilot.navigation.config import DataLinkLossAction
from autopilot.navigation.events import Severity
from autopilot.navigation.geofence import FenceAction
from autopilot.navigation.modes import FlightMode


class FailsafeAction(Enum):
    """What the commander does for one failsafe step."""

    NONE = "none"
    """Nothing but tell the operator (a failsafe condition cleared)."""
    WARN = "warn"
    """Warn the operator; the flight goes on."""
    HOLD = "hold"
    """Brake and hold where the vehicle stops (AUTO.LOITER)."""
    RETURN = "return"
    """Return to launch (AUTO.RTL), unless returning already."""
    LAND = "land"
    """Land where the vehicle is (AUTO.LAND), unless landing already."""
    TERMINATE = "terminate"
    """Flight termination: motors off at once (disarm), wherever the vehicle is."""

    @property
    def severity(self) -> Severity:
        """The STATUSTEXT severity of the step's text."""
        return {
            FailsafeAction.NONE: Severity.INFO, FailsafeAction.WARN: Severity.WARNING,
            FailsafeAction.TERMINATE: Severity.EMERGENCY,
        }.get(self, Severity.CRITICAL)


@dataclass(frozen=True)
class FailsafeInputs:
    """What the failsafes read at one update."""

    health: VehicleHealth
    """Estimator, sensors, GCS link and offboard stream."""
    in_air: bool
    """The land detector does not say landed."""
    mode: FlightMode
    """The flight mode now."""
    home_set: bool
    """A home to return to."""
    offboard_followed: bool
    """An offboard setpoint is in force (OFFBOARD follows a stream)."""
    guided_climb: bool
    """A takeoff climb flown in OFFBOARD is under way."""
    datalink_loss_action: int
    """NAV_DLL_ACT (:class:`~autopilot.navigation.config.DataLinkLossAction`)."""
    fence_breach: str | None = None
    """What of the geofence is breached, e.g. "maximum altitude (20 m)"; None: inside (or no fence)."""
    fence_action: int = FenceAction.HOLD
    """GF_ACTION (:class:`~autopilot.navigation.geofence.FenceAction`)."""
    battery_warning: BatteryWarning = BatteryWarning.NONE
    """How low the battery is (:class:`~.battery.BatteryMonitor`)."""
    battery_remaining_frac: float | None = None
    """Charge left, 0…1, for the operator's text; None: no battery monitored."""
    low_battery_action: int = LowBatteryAction.WARN
    """COM_LOW_BAT_ACT (:class:`~autopilot.navigation.battery.LowBatteryAction`)."""
    attitude_failure: str | None = None
    """What the failure detector saw while armed, e.g. "roll 95 deg"; None: attitude under control."""


@dataclass(frozen=True)
class FailsafeLatches:
    """Failsafes in force since they triggered, until their cause clears."""

    estimator: bool = False
    """Estimator or sensors lost in the air: landing."""
    gcs_link: bool = False
    """GCS link lost in the air: NAV_DLL_ACT taken."""
    battery: BatteryWarning = BatteryWarning.NONE
    """The highest battery level acted on (it never falls: a pack does not recharge in flight)."""
    fence: bool = False
    """Geofence breached in the air: GF_ACTION taken; cleared once inside again."""


@dataclass(frozen=True)
class FailsafeStep:
    """One thing to do: the action, and what the operator is told (STATUSTEXT)."""

    action: FailsafeAction
    reason: str


@dataclass(frozen=True)
class FailsafeVerdict:
    """The answer of :func:`evaluate`."""

    latches: FailsafeLatches
    """The latches after this update: pass them to the next one."""
    steps: tuple[FailsafeStep, ...]
    """To apply in this order (each may change the mode the next was decided for)."""
    stop_offboard: bool
    """Forget the offboard setpoint in force (its stream is lost), before the steps."""


def evaluate(inputs: FailsafeInputs, latches: FailsafeLatches) -> FailsafeVerdict:
    """The failsafe steps for ``inputs``, given the ``latches`` of the previous update (see the module
    docstring). Each step is decided on the mode the steps before it leave."""
    health, in_air = inputs.health, inputs.in_air
    mode, followed = inputs.mode, inputs.offboard_followed
    estimator, gcs_link, battery, fence = latches.estimator, latches.gcs_link, latches.battery, latches.fence
    steps: list[FailsafeStep] = []
    if inputs.attitude_failure is not None:  # nothing else matters: the motors go off
        return FailsafeVerdict(latches, (FailsafeStep(
            FailsafeAction.TERMINATE, f"Failsafe: attitude failure ({inputs.attitude_failure}), terminating"
        ),), stop_offboard=False)
    estimator_bad = not (health.ekf_healthy and health.sensors_present)
    if estimator_bad and in_air and not estimator:
        estimator = True
        why = "sensors lost" if not health.sensors_present else "EKF unhealthy"
        steps.append(FailsafeStep(FailsafeAction.LAND, f"Failsafe: {why}, landing"))
        if mode != modes.LAND:
            mode, followed = modes.LAND, False  # a mode change forgets the offboard setpoint
    elif not estimator_bad and estimator:
        estimator = False
        steps.append(FailsafeStep(FailsafeAction.NONE, "Estimator healthy again"))
    stop_offboard = followed and not health.offboard_signal_ok
    if stop_offboard and (in_air or inputs.guided_climb):  # a climb under way stops too
        steps.append(FailsafeStep(FailsafeAction.HOLD, "Failsafe: offboard setpoints lost, holding"))
        mode = modes.LOITER
    if not health.gcs_link_ok and in_air and not gcs_link:
        gcs_link = True
        steps.append(_datalink_lost(inputs.datalink_loss_action, estimator, mode, inputs.home_set))
        mode = _mode_after(steps[-1].action, mode)
    elif health.gcs_link_ok and gcs_link:
        gcs_link = False
        steps.append(FailsafeStep(FailsafeAction.NONE, "GCS link regained"))
    if inputs.battery_warning > battery and in_air:
        battery = inputs.battery_warning
        steps.append(_battery_step(inputs, estimator, mode))
        mode = _mode_after(steps[-1].action, mode)
    if inputs.fence_breach is not None and in_air and not fence:
        fence = True
        step = _fence_step(inputs, inputs.fence_breach, estimator, mode)
        if step is not None:
            steps.append(step)
            mode = _mode_after(step.action, mode)
    elif inputs.fence_breach is None:
        fence = False
    return FailsafeVerdict(
        dataclasses.replace(latches, estimator=estimator, gcs_link=gcs_link, battery=battery, fence=fence),
        tuple(steps), stop_offboard,
    )


def _mode_after(action: FailsafeAction, mode: FlightMode) -> FlightMode:
    """The mode the commander leaves after applying ``action`` in ``mode``."""
    if action == FailsafeAction.HOLD:
        return modes.LOITER
    if action == FailsafeAction.RETURN:
        return modes.RTL
    if action == FailsafeAction.LAND:
        return modes.LAND
    return mode


_BATTERY_ACTIONS = {  # (COM_LOW_BAT_ACT, level) -> action; missing: warn
    (LowBatteryAction.RETURN, BatteryWarning.CRITICAL): FailsafeAction.RETURN,
    (LowBatteryAction.RETURN, BatteryWarning.EMERGENCY): FailsafeAction.RETURN,
    (LowBatteryAction.LAND, BatteryWarning.CRITICAL): FailsafeAction.LAND,
    (LowBatteryAction.LAND, BatteryWarning.EMERGENCY): FailsafeAction.LAND,
    (LowBatteryAction.RETURN_THEN_LAND, BatteryWarning.CRITICAL): FailsafeAction.RETURN,
    (LowBatteryAction.RETURN_THEN_LAND, BatteryWarning.EMERGENCY): FailsafeAction.LAND,
}


_FENCE_ACTIONS = {
    FenceAction.WARN: FailsafeAction.WARN,
    FenceAction.HOLD: FailsafeAction.HOLD,
    FenceAction.RETURN: FailsafeAction.RETURN,
    FenceAction.TERMINATE: FailsafeAction.TERMINATE,
    FenceAction.LAND: FailsafeAction.LAND,
}


def _fence_step(inputs: FailsafeInputs, what: str, estimator: bool, mode: FlightMode) -> FailsafeStep | None:
    """GF_ACTION's step for a breach of ``what`` (None for GF_ACTION 0)."""
    action = _FENCE_ACTIONS.get(FenceAction(inputs.fence_action))
    if action is None:
        return None
    if action == FailsafeAction.RETURN and not inputs.home_set:
        action = FailsafeAction.LAND
    if action in (FailsafeAction.HOLD, FailsafeAction.RETURN, FailsafeAction.LAND) and (
        estimator or mode == modes.LAND
    ):
        action = FailsafeAction.WARN
    verb = {
        FailsafeAction.HOLD: "holding", FailsafeAction.RETURN: "returning", FailsafeAction.LAND: "landing",
        FailsafeAction.TERMINATE: "terminating",
    }.get(action)
    if verb is None:
        return FailsafeStep(action, f"Geofence breached: {what}")
    return FailsafeStep(action, f"Failsafe: geofence breached ({what}), {verb}")


def _battery_step(inputs: FailsafeInputs, estimator: bool, mode: FlightMode) -> FailsafeStep:
    """The step of a battery level newly reached in the air: COM_LOW_BAT_ACT's action, a landing for a
    return without home, and a warning while landing already (a return would undo the landing)."""
    level = inputs.battery_warning
    action = _BATTERY_ACTIONS.get((LowBatteryAction(inputs.low_battery_action), level), FailsafeAction.WARN)
    if action == FailsafeAction.RETURN and not inputs.home_set:
        action = FailsafeAction.LAND
    if action != FailsafeAction.WARN and (estimator or mode == modes.LAND):
        action = FailsafeAction.WARN
    frac = inputs.battery_remaining_frac
    left = f" ({100.0 * frac:.0f} % left)" if frac is not None else ""
    what = f"battery {level.name.lower()}{left}"
    if action == FailsafeAction.RETURN:
        return FailsafeStep(action, f"Failsafe: {what}, returning")
    if action == FailsafeAction.LAND:
        return FailsafeStep(action, f"Failsafe: {what}, landing")
    return FailsafeStep(FailsafeAction.WARN, f"{what[0].upper()}{what[1:]}")


def _datalink_lost(action: int, estimator: bool, mode: FlightMode, home_set: bool) -> FailsafeStep:
    """NAV_DLL_ACT's step: a warning only while the estimator failsafe lands or the vehicle lands."""
    if estimator or action == DataLinkLossAction.DISABLED or mode == modes.LAND:
        return FailsafeStep(FailsafeAction.WARN, "GCS link lost")
    if action == DataLinkLossAction.HOLD:
        return FailsafeStep(FailsafeAction.HOLD, "Failsafe: GCS link lost, holding")
    if action == DataLinkLossAction.RETURN and home_set:
        return FailsafeStep(FailsafeAction.RETURN, "Failsafe: GCS link lost, returning")
    return FailsafeStep(FailsafeAction.LAND, "Failsafe: GCS link lost, landing")
