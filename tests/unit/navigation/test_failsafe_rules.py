"""The failsafe rules as a pure function (navigation/failsafe.py): health and flight facts in, the
steps to take out, with no vehicle around them."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.navigation import modes
from autopilot.navigation.config import DataLinkLossAction
from autopilot.navigation.events import Severity
from autopilot.navigation.failsafe import (
    FailsafeAction,
    FailsafeInputs,
    FailsafeLatches,
    FailsafeStep,
    evaluate,
)

from .conftest import HEALTHY

NONE, WARN, HOLD = FailsafeAction.NONE, FailsafeAction.WARN, FailsafeAction.HOLD
RETURN, LAND = FailsafeAction.RETURN, FailsafeAction.LAND
CLEAR = FailsafeLatches()
HOVERING = FailsafeInputs(
    HEALTHY,
    in_air=True,
    mode=modes.LOITER,
    home_set=True,
    offboard_followed=False,
    guided_climb=False,
    datalink_loss_action=DataLinkLossAction.RETURN,
)


def inputs(base: FailsafeInputs = HOVERING, **health: bool) -> FailsafeInputs:
    """``base`` with some health flags changed."""
    return dataclasses.replace(base, health=dataclasses.replace(base.health, **health))


def actions(inputs: FailsafeInputs, latches: FailsafeLatches = CLEAR) -> list[tuple[FailsafeAction, str]]:
    return [(s.action, s.reason) for s in evaluate(inputs, latches).steps]


def test_healthy_in_flight_there_is_nothing_to_do() -> None:
    verdict = evaluate(HOVERING, CLEAR)
    assert (verdict.steps, verdict.latches, verdict.stop_offboard) == ((), CLEAR, False)


def test_estimator_loss_in_the_air_lands_once_until_it_is_healthy_again() -> None:
    # GIVEN a hovering vehicle WHEN the EKF reports unhealthy
    verdict = evaluate(inputs(ekf_healthy=False), CLEAR)
    # THEN land, say why, and latch
    assert verdict.steps == (FailsafeStep(LAND, "Failsafe: EKF unhealthy, landing"),)
    assert verdict.latches.estimator
    # AND while it stays unhealthy nothing more is asked
    assert actions(inputs(ekf_healthy=False), verdict.latches) == []
    # AND once healthy again the operator hears it and the latch clears
    healthy_again = evaluate(HOVERING, verdict.latches)
    assert healthy_again.steps == (FailsafeStep(NONE, "Estimator healthy again"),)
    assert not healthy_again.latches.estimator


def test_sensor_loss_names_the_sensors() -> None:
    assert actions(inputs(sensors_present=False, ekf_healthy=False)) == [
        (LAND, "Failsafe: sensors lost, landing")
    ]


def test_estimator_loss_on_the_ground_triggers_nothing() -> None:
    on_ground = dataclasses.replace(HOVERING, in_air=False)
    verdict = evaluate(inputs(on_ground, ekf_healthy=False), CLEAR)
    assert verdict.steps == () and not verdict.latches.estimator


@pytest.mark.parametrize(
    ("nav_dll_act", "step"),
    [
        (DataLinkLossAction.DISABLED, (WARN, "GCS link lost")),
        (DataLinkLossAction.HOLD, (HOLD, "Failsafe: GCS link lost, holding")),
        (DataLinkLossAction.RETURN, (RETURN, "Failsafe: GCS link lost, returning")),
        (DataLinkLossAction.LAND, (LAND, "Failsafe: GCS link lost, landing")),
    ],
)
def test_gcs_link_loss_in_the_air_takes_nav_dll_act(nav_dll_act: int, step) -> None:
    given = dataclasses.replace(HOVERING, datalink_loss_action=nav_dll_act)
    assert actions(inputs(given, gcs_link_ok=False)) == [step]


def test_gcs_link_loss_latches_until_the_link_is_back() -> None:
    lost = evaluate(inputs(gcs_link_ok=False), CLEAR)
    assert lost.latches.gcs_link
    assert actions(inputs(gcs_link_ok=False), lost.latches) == []
    back = evaluate(HOVERING, lost.latches)
    assert back.steps == (FailsafeStep(NONE, "GCS link regained"),) and not back.latches.gcs_link


def test_gcs_link_loss_without_home_lands_instead_of_returning() -> None:
    no_home = dataclasses.replace(HOVERING, home_set=False)
    assert actions(inputs(no_home, gcs_link_ok=False)) == [(LAND, "Failsafe: GCS link lost, landing")]


def test_gcs_link_loss_while_landing_only_warns() -> None:
    landing = dataclasses.replace(HOVERING, mode=modes.LAND)
    assert actions(inputs(landing, gcs_link_ok=False)) == [(WARN, "GCS link lost")]


def test_gcs_link_loss_on_the_ground_triggers_nothing() -> None:
    on_ground = dataclasses.replace(HOVERING, in_air=False)
    verdict = evaluate(inputs(on_ground, gcs_link_ok=False), CLEAR)
    assert verdict.steps == () and not verdict.latches.gcs_link


def test_estimator_loss_wins_over_gcs_link_loss() -> None:
    # WHEN both are lost at once THEN the estimator lands and the link loss only warns
    assert actions(inputs(ekf_healthy=False, gcs_link_ok=False)) == [
        (LAND, "Failsafe: EKF unhealthy, landing"),
        (WARN, "GCS link lost"),
    ]


def test_gcs_link_loss_during_an_estimator_landing_only_warns() -> None:
    latched = FailsafeLatches(estimator=True)
    assert actions(inputs(ekf_healthy=False, gcs_link_ok=False), latched) == [(WARN, "GCS link lost")]


FOLLOWING = dataclasses.replace(
    inputs(offboard_signal_ok=True), mode=modes.OFFBOARD, offboard_followed=True
)


def test_offboard_stream_loss_in_the_air_stops_following_and_holds() -> None:
    verdict = evaluate(inputs(FOLLOWING, offboard_signal_ok=False), CLEAR)
    assert verdict.stop_offboard
    assert verdict.steps == (FailsafeStep(HOLD, "Failsafe: offboard setpoints lost, holding"),)
    assert not evaluate(FOLLOWING, CLEAR).stop_offboard  # while setpoints arrive


def test_offboard_stream_loss_on_the_ground_only_stops_following_unless_climbing() -> None:
    on_ground = dataclasses.replace(FOLLOWING, in_air=False)
    idle = evaluate(inputs(on_ground, offboard_signal_ok=False), CLEAR)
    assert idle.stop_offboard and idle.steps == ()
    climbing = dataclasses.replace(on_ground, guided_climb=True)
    assert actions(inputs(climbing, offboard_signal_ok=False)) == [
        (HOLD, "Failsafe: offboard setpoints lost, holding")
    ]


def test_offboard_stream_loss_with_nothing_followed_triggers_nothing() -> None:
    not_following = dataclasses.replace(FOLLOWING, offboard_followed=False)
    verdict = evaluate(inputs(not_following, offboard_signal_ok=False), CLEAR)
    assert not verdict.stop_offboard and verdict.steps == ()


def test_each_step_is_decided_on_the_mode_the_steps_before_leave() -> None:
    # GIVEN OFFBOARD following a stream WHEN the estimator, the stream and the link are lost at once
    lost = evaluate(inputs(FOLLOWING, ekf_healthy=False, offboard_signal_ok=False, gcs_link_ok=False), CLEAR)
    # THEN landing leaves OFFBOARD (the setpoint is forgotten with it), so no hold, and the link only warns
    assert [s.action for s in lost.steps] == [LAND, WARN] and not lost.stop_offboard
    # AND a hold for the stream comes before NAV_DLL_ACT's return
    held = evaluate(inputs(FOLLOWING, offboard_signal_ok=False, gcs_link_ok=False), CLEAR)
    assert [s.action for s in held.steps] == [HOLD, RETURN]
    # (the hold leaves LAND too, so the link loss returns rather than warns)
    from_land = dataclasses.replace(FOLLOWING, mode=modes.LAND)
    held_from_land = evaluate(inputs(from_land, offboard_signal_ok=False, gcs_link_ok=False), CLEAR)
    assert [s.action for s in held_from_land.steps] == [HOLD, RETURN]


def test_the_operator_hears_failsafes_as_critical_and_recoveries_as_info() -> None:
    assert LAND.severity == HOLD.severity == RETURN.severity == Severity.CRITICAL
    assert (WARN.severity, NONE.severity) == (Severity.WARNING, Severity.INFO)

