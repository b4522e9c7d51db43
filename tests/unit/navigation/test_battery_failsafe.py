"""The battery's warning levels and the failsafe on them (BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR,
COM_LOW_BAT_ACT as PX4): the pure monitor and rules, then a commander flown by the ideal vehicle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from autopilot.navigation import modes
from autopilot.navigation.battery import (
    BatteryConfig,
    BatteryMonitor,
    BatteryWarning,
    LowBatteryAction,
    battery_warning,
)
from autopilot.navigation.config import DataLinkLossAction, SafetyConfig
from autopilot.navigation.failsafe import FailsafeAction, FailsafeInputs, FailsafeLatches, evaluate
from autopilot.paramspec import specs_of
from flightkit.frames import ned_to_geodetic

from .conftest import HEALTHY, HOME, IdealVehicle

NONE, LOW, CRITICAL, EMERGENCY = BatteryWarning
WARN, RETURN, LAND = FailsafeAction.WARN, FailsafeAction.RETURN, FailsafeAction.LAND
HOVERING = FailsafeInputs(
    HEALTHY, in_air=True, mode=modes.LOITER, home_set=True, offboard_followed=False, guided_climb=False,
    datalink_loss_action=DataLinkLossAction.RETURN,
)


def battery(level: BatteryWarning, action: LowBatteryAction, **facts: object) -> FailsafeInputs:
    return dataclasses.replace(
        HOVERING, battery_warning=level, battery_remaining_frac=0.06, low_battery_action=action, **facts
    )


def test_the_parameters_are_px4s() -> None:
    specs = {s.name: s for s in specs_of(BatteryConfig)}
    assert {n: s.default for n, s in specs.items()} == {
        "BAT_LOW_THR": 0.15, "BAT_CRIT_THR": 0.07, "BAT_EMERGEN_THR": 0.05, "COM_LOW_BAT_ACT": 0
    }
    assert specs["COM_LOW_BAT_ACT"].param_type == "INT32" and specs["COM_LOW_BAT_ACT"].max_value == 3


@pytest.mark.parametrize(
    ("remaining", "level"), [(1.0, NONE), (0.15, NONE), (0.149, LOW), (0.069, CRITICAL), (0.049, EMERGENCY)]
)
def test_levels_follow_the_thresholds(remaining: float, level: BatteryWarning) -> None:
    assert battery_warning(remaining, BatteryConfig()) == level


def test_armed_the_level_only_rises_disarmed_it_follows_the_charge() -> None:
    monitor, config = BatteryMonitor(), BatteryConfig()
    assert monitor.update(0.10, armed=True, config=config) == LOW
    assert monitor.update(0.20, armed=True, config=config) == LOW  # a recovering voltage clears nothing
    assert monitor.update(0.20, armed=False, config=config) == NONE
    assert monitor.update(None, armed=True, config=config) == NONE  # no battery: nothing to warn of


@pytest.mark.parametrize(
    ("action", "level", "expected"),
    [
        (LowBatteryAction.WARN, LOW, WARN),
        (LowBatteryAction.WARN, CRITICAL, WARN),
        (LowBatteryAction.WARN, EMERGENCY, WARN),
        (LowBatteryAction.RETURN, LOW, WARN),
        (LowBatteryAction.RETURN, CRITICAL, RETURN),
        (LowBatteryAction.RETURN, EMERGENCY, RETURN),
        (LowBatteryAction.LAND, CRITICAL, LAND),
        (LowBatteryAction.LAND, EMERGENCY, LAND),
        (LowBatteryAction.RETURN_THEN_LAND, LOW, WARN),
        (LowBatteryAction.RETURN_THEN_LAND, CRITICAL, RETURN),
        (LowBatteryAction.RETURN_THEN_LAND, EMERGENCY, LAND),
    ],
)
def test_com_low_bat_act_decides_each_level(
    action: LowBatteryAction, level: BatteryWarning, expected: FailsafeAction
) -> None:
    verdict = evaluate(battery(level, action), FailsafeLatches())
    assert [s.action for s in verdict.steps] == [expected]
    assert verdict.latches.battery == level
    assert "battery" in verdict.steps[0].reason.lower() and "6 % left" in verdict.steps[0].reason


def test_each_level_acts_once_and_only_in_the_air() -> None:
    critical = battery(CRITICAL, LowBatteryAction.RETURN_THEN_LAND)
    latched = evaluate(critical, FailsafeLatches()).latches
    assert evaluate(critical, latched).steps == ()
    assert evaluate(dataclasses.replace(critical, in_air=False), FailsafeLatches()).steps == ()


def test_a_return_without_home_lands_and_a_landing_is_not_undone() -> None:
    no_home = evaluate(battery(CRITICAL, LowBatteryAction.RETURN, home_set=False), FailsafeLatches())
    assert [s.action for s in no_home.steps] == [LAND]
    landing = evaluate(battery(CRITICAL, LowBatteryAction.RETURN, mode=modes.LAND), FailsafeLatches())
    assert [s.action for s in landing.steps] == [WARN]


def _drain(vehicle: IdealVehicle, remaining: float) -> None:
    vehicle.health = dataclasses.replace(vehicle.health, battery_remaining_frac=remaining)
    vehicle.step()


def test_commander_warns_returns_then_lands_as_the_pack_drains(hovering: IdealVehicle) -> None:
    # GIVEN COM_LOW_BAT_ACT 3 and a hovering vehicle 20 m from home
    c = hovering.commander
    c.set_safety_config(SafetyConfig(BatteryConfig(action=LowBatteryAction.RETURN_THEN_LAND)))
    c.reposition(*ned_to_geodetic(np.array([20.0, 0.0, -5.0]), *HOME))
    hovering.run_for(15.0)
    # WHEN the charge falls below 15 %: a warning only
    _drain(hovering, 0.14)
    assert c.mode == modes.LOITER and "Battery low (14 % left)" in hovering.texts()
    assert c.battery_warning == LOW
    # WHEN below 7 %: return
    _drain(hovering, 0.06)
    assert c.mode == modes.RTL and "Failsafe: battery critical (6 % left), returning" in hovering.texts()
    hovering.run_for(2.0)
    # WHEN below 5 %: land where it is
    _drain(hovering, 0.04)
    assert c.mode == modes.LAND and "Failsafe: battery emergency (4 % left), landing" in hovering.texts()
    hovering.run_until(lambda: not c.armed, timeout_s=60.0)
    assert np.linalg.norm(hovering.pos_ned_m[:2]) > 5.0  # down where the emergency came, not at home
    # THEN on the ground a critical pack refuses arming
    outcome = c.arm()
    assert not outcome.accepted and "battery emergency" in outcome.reason


def test_default_action_only_warns(hovering: IdealVehicle) -> None:
    _drain(hovering, 0.04)
    assert hovering.commander.mode == modes.LOITER
    assert "Battery emergency (4 % left)" in hovering.texts()
