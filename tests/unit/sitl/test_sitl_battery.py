"""The flight pack and motor failures in the plant: drain, voltage under load, sag, BATTERY_STATUS,
motors off or degraded; and that a pack without sag leaves the flight exactly as it was."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from flightkit.airframe import Airframe, BatteryPack, load_battery_pack
from flightkit.transport import mavlink
from sitl.battery import Battery, BatteryConfig, hover_endurance_s, load_current_a, shaft_power_w
from sitl.motor_failures import MotorFailure, MotorHealth, failures_of_command, parse_motor_failure
from sitl.plant import Plant, PlantConfig
from tests.unit.sitl.helpers import airborne_at_hover, hover_command

DOCS = Path(__file__).resolve().parents[3] / "docs" / "plant.md"


@pytest.fixture
def pack() -> BatteryPack:
    """The airframe file's pack (3S 2200 mAh)."""
    return load_battery_pack()


def _hover_power_w(airframe: Airframe) -> float:
    w = airframe.hover_rotor_speed_radps
    return shaft_power_w((w, w, w, w), airframe.drag_torque_coeff_nm_s2)


def _messages(plant: Plant, frames: int, commands: tuple[float, float, float, float]) -> list:
    out = []
    for _ in range(frames):
        out += [m for d in plant.frame() for m in mavlink.MAVLink(None).parse_buffer(d)]
        plant.advance(commands)
    return out


def test_the_airframe_file_states_a_3s_pack(pack: BatteryPack) -> None:
    assert (pack.cells, pack.capacity_mah) == (3, 2200.0)
    assert pack.full_voltage_v == pytest.approx(12.6)


def test_hover_draws_its_power_through_the_internal_resistance(pack: BatteryPack, airframe: Airframe) -> None:
    # GIVEN a full pack WHEN the rotors hover for one second
    battery = Battery(pack)
    shaft_w = _hover_power_w(airframe)
    for _ in range(250):
        battery.advance(shaft_w, 0.004)
    # THEN the pack delivers shaft power / efficiency + avionics, its voltage sags by I R below the
    # resting voltage, and the charge drawn is I t
    r = battery.reading()
    electrical_w = shaft_w / pack.motor_efficiency + pack.avionics_power_w
    assert r.voltage_v * r.current_a == pytest.approx(electrical_w, rel=1e-9)
    assert battery.open_circuit_voltage_v - r.voltage_v == pytest.approx(r.current_a * 0.03, rel=1e-3)
    assert 5.0 < r.current_a < 7.0  # ~70 W at ~12.4 V
    assert r.consumed_mah == pytest.approx(r.current_a / 3.6, rel=1e-3)
    assert r.energy_consumed_j == pytest.approx(electrical_w, rel=1e-3)


def test_voltage_follows_the_cell_curve_as_the_pack_drains(pack: BatteryPack) -> None:
    battery = Battery(pack)
    battery.consumed_mah = 1100.0  # half the charge drawn
    assert battery.remaining_frac == 0.5
    assert battery.open_circuit_voltage_v == pytest.approx(3 * 3.84)
    battery.consumed_mah = 5000.0  # overdrawn: the curve's end, nothing left
    assert battery.remaining_frac == 0.0
    assert battery.open_circuit_voltage_v == pytest.approx(3 * 3.27)


def test_asking_more_than_the_pack_can_give_draws_its_maximum_power_current() -> None:
    assert load_current_a(12.0, 0.03, 12.0**2 / (4 * 0.03) * 2) == pytest.approx(12.0 / (2 * 0.03))
    assert load_current_a(12.0, 0.0, 120.0) == 10.0


def test_the_hover_flight_time_in_the_docs_is_the_models(pack: BatteryPack, airframe: Airframe) -> None:
    text = DOCS.read_text()
    stated = {
        float(m.group(2)): float(m.group(1)) for m in re.finditer(r"(\d+\.\d) min to (\d+) % left", text)
    }
    assert set(stated) == {0.0, 15.0}, "docs/plant.md states hover time to 0 % and 15 % left"
    for left_pct, minutes in stated.items():
        assert hover_endurance_s(pack, airframe, left_pct / 100) / 60 == pytest.approx(minutes, abs=0.05)


def test_a_pack_without_sag_leaves_the_flight_bit_for_bit(pack: BatteryPack, airframe: Airframe) -> None:
    # GIVEN the same plant with and without a (tiny, nearly drained) battery, no sag
    c = hover_command(airframe)
    small = BatteryConfig(pack).with_capacity(5.0)
    without = Plant(PlantConfig(airframe), airborne_at_hover(airframe))
    with_pack = Plant(PlantConfig(airframe, battery=small), airborne_at_hover(airframe))
    # WHEN both fly the same full-throttle commands for 2 s
    for _ in range(500):
        without.frame()
        with_pack.frame()
        without.advance((1.0, c, 1.0, c))
        with_pack.advance((1.0, c, 1.0, c))
    # THEN the states are identical though the pack is empty
    assert with_pack.battery is not None and with_pack.battery.remaining_frac == 0.0
    assert with_pack.state == without.state


def test_with_sag_a_drained_pack_cannot_reach_full_speed(pack: BatteryPack, airframe: Airframe) -> None:
    config = PlantConfig(airframe, battery=BatteryConfig(pack, sag=True))
    plant = Plant(config, airborne_at_hover(airframe, -50.0))
    assert plant.battery is not None
    plant.battery.consumed_mah = 0.95 * pack.capacity_mah
    _messages(plant, 100, (1.0,) * 4)
    # the loaded voltage is below 11.1 V: the motors top out at V / 11.1 of their maximum speed
    limit = plant.battery.speed_limit_frac()
    assert limit < 0.95
    for w in plant.state.rotor_speeds_radps:
        assert w == pytest.approx(limit * airframe.rotor_speed_max_radps, rel=0.02)


def test_battery_status_at_10_hz_carries_the_packs_numbers(pack: BatteryPack, airframe: Airframe) -> None:
    plant = Plant(PlantConfig(airframe, battery=BatteryConfig(pack)), airborne_at_hover(airframe))
    c = hover_command(airframe)
    messages = _messages(plant, 500, (c,) * 4)
    batteries = [m for m in messages if m.get_type() == "BATTERY_STATUS"]
    assert len(batteries) == 20
    last = batteries[-1]
    cells = [v for v in last.voltages if v != 65535]
    assert len(cells) == 3
    assert sum(cells) / 1000 == pytest.approx(plant.battery.voltage_v, abs=0.01)  # type: ignore[union-attr]
    assert last.current_battery == pytest.approx(plant.battery.current_a * 100, abs=1)  # type: ignore[union-attr]
    assert last.battery_remaining == 100 and last.current_consumed == 3  # ~1.9 s at ~5.9 A
    assert last.type == mavlink.MAV_BATTERY_TYPE_LIPO


def test_a_plant_without_a_pack_sends_no_battery_status(airframe: Airframe) -> None:
    kinds = {m.get_type() for m in _messages(Plant(PlantConfig(airframe)), 50, (0.0,) * 4)}
    assert "BATTERY_STATUS" not in kinds


@pytest.mark.parametrize(
    ("text", "failure"),
    [
        ("2:0", MotorFailure(2, 0.0, 0.0)),
        ("1:0.6@20", MotorFailure(1, 0.6, 20.0)),
        ("4:1@0.5", MotorFailure(4, 1.0, 0.5)),
    ],
)
def test_motor_failure_flags_parse(text: str, failure: MotorFailure) -> None:
    assert parse_motor_failure(text) == failure


@pytest.mark.parametrize("text", ["5:0", "0:0.5", "1:1.5", "1:-0.1", "1", "1:x", "1:0@-3", "1:0@later"])
def test_bad_motor_failure_flags_say_what_is_expected(text: str) -> None:
    with pytest.raises(ValueError, match="N:FRACTION"):
        parse_motor_failure(text)


def test_inject_failure_commands_become_motor_failures() -> None:
    assert failures_of_command(mavlink.FAILURE_TYPE_OFF, 3, 0.0, 2.0) == [MotorFailure(3, 0.0, 2.0)]
    assert failures_of_command(mavlink.FAILURE_TYPE_WRONG, 1, 0.0, 0.0) == [MotorFailure(1, 0.7, 0.0)]
    assert failures_of_command(mavlink.FAILURE_TYPE_WRONG, 1, 0.4, 0.0) == [MotorFailure(1, 0.4, 0.0)]
    assert [f.motor for f in failures_of_command(mavlink.FAILURE_TYPE_OK, 0, 0.0, 0.0)] == [1, 2, 3, 4]
    with pytest.raises(ValueError, match="not supported"):
        failures_of_command(mavlink.FAILURE_TYPE_STUCK, 1, 0.0, 0.0)
    with pytest.raises(ValueError, match="motors are 1-4"):
        failures_of_command(mavlink.FAILURE_TYPE_OFF, 6, 0.0, 0.0)


def test_motor_health_applies_failures_at_their_time_and_recovers() -> None:
    health = MotorHealth()
    health.schedule(MotorFailure(2, 0.25, 1.0))
    assert health.update(0.5) == [] and health.speed_factors is None
    assert health.update(1.0) == [MotorFailure(2, 0.25, 1.0)]
    assert health.speed_factors == (1.0, 0.5, 1.0, 1.0)  # a quarter of the thrust at half the speed
    health.schedule(MotorFailure(2, 1.0, 2.0))
    health.update(2.0)
    assert health.speed_factors is None and not health.failed


def test_a_motor_off_in_flight_spins_down_and_the_vehicle_rolls(airframe: Airframe) -> None:
    # GIVEN a hovering plant WHEN motor 2 (right) fails off at 0.2 s
    c = hover_command(airframe)
    config = dataclasses.replace(PlantConfig(airframe), motor_failures=(MotorFailure(2, 0.0, 0.2),))
    plant = Plant(config, airborne_at_hover(airframe, -30.0))
    _messages(plant, 100, (c,) * 4)
    # THEN motor 2 has stopped, the others still turn, and the body rolls towards the dead motor
    w1, w2, w3, w4 = plant.state.rotor_speeds_radps
    assert w2 < 1.0 and min(w1, w3, w4) > 300.0
    assert plant.state.rates_frd_rps[0] > 1.0  # rolling right (positive roll), towards motor 2
