"""The ``sitl`` command line: every bad value gets one clear line and a non-zero exit."""

from __future__ import annotations

import socket

import pytest

from flightkit.home import GeodeticPoint
from sitl.__main__ import build_config, main, parse_args
from sitl.motor_failures import MotorFailure


@pytest.mark.parametrize(
    ("args", "mentions"),
    [
        (["--speed", "-1"], "--speed"),
        (["--mass-scale", "0"], "--mass-scale"),
        (["--inertia-scale", "-2"], "--inertia-scale"),
        (["--home", "47.4,8.5"], "--home"),
        (["--home", "95,8.5,400"], "latitude"),
        (["--wind", "north,0,0"], "--wind"),
        (["--seed", "-3"], "--seed"),
        (["--gps-latency-ms", "-5"], "--gps-latency-ms"),
        (["--listen", "127.0.0.1"], "address"),
        (["--listen", "localhost:70000"], "address"),
        (["--imu-rate-hz", "300"], "IMU rate"),
        (["--battery-capacity-mah", "0"], "--battery-capacity-mah"),
        (["--motor-failure", "5:0"], "motors are 1-4"),
        (["--motor-failure", "1:0.5@x"], "N:FRACTION[@T_S]"),
        (["--thrust-coeff-scale", "0"], "--thrust-coeff-scale"),
        (["--torque-coeff-scale", "x"], "--torque-coeff-scale"),
        (["--motor-tau-scale", "-1"], "--motor-tau-scale"),
        (["--motor-max-scale", "inf"], "--motor-max-scale"),
        (["--drag-scale", "-0.5"], "--drag-scale"),
        (["--cg-offset", "0.1,0"], "--cg-offset"),
        (["--cg-offset=0.4,0,0"], "centre-of-gravity offset"),
        (["--gps-noise-scale", "-1"], "--gps-noise-scale"),
        (["--gust-step", "0,3,0"], "N,E,D@T_S[:DURATION_S]"),
        (["--gust-step", "0,3@5"], "N,E,D@T_S[:DURATION_S]"),
        (["--gust-step", "0,3,0@5:0"], "duration 0 s is not > 0"),
        (["--gust-step", "0,3,0@5:"], "N,E,D@T_S[:DURATION_S]"),
        (["--payload-change", "0.2"], "KG@T_S"),
        (["--payload-change", "0.2@-1"], "time -1 s is not >= 0"),
        (["--payload-change=-0.9@10"], "the mass must stay > 0"),
    ],
)
def test_bad_values_give_one_line_and_a_non_zero_exit(
    args: list[str], mentions: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code != 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and mentions in lines[0] and lines[0].startswith("sitl: error:")


def test_port_in_use_gives_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        with pytest.raises(SystemExit) as exit_info:
            main(["--listen", f"127.0.0.1:{busy.getsockname()[1]}"])
    assert exit_info.value.code != 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "in use" in lines[0]


def test_defaults_follow_the_contract() -> None:
    args = parse_args([])
    assert args.listen == "127.0.0.1:4560"
    assert (args.speed, args.seed, args.mass_scale, args.inertia_scale) == (1.0, 0, 1.0, 1.0)
    assert args.home == GeodeticPoint(47.397742, 8.545594, 488.0)
    assert args.wind == (0.0, 0.0, 0.0)
    assert (args.physics_rate_hz, args.imu_rate_hz, args.gps_latency_ms) == (1000, 250, 0)
    assert not args.no_noise
    assert (args.battery_capacity_mah, args.battery_sag, args.motor_failure) == (None, False, [])


def test_battery_and_motor_failure_flags_reach_the_plant_config() -> None:
    config = build_config(parse_args(["--battery-capacity-mah", "60", "--battery-sag",
                                      "--motor-failure", "2:0@12", "--motor-failure", "1:0.5"]))
    assert config.battery is not None and config.battery.sag
    assert config.battery.pack.capacity_mah == 60.0 and config.battery.pack.cells == 3
    assert config.motor_failures == (MotorFailure(2, 0.0, 12.0), MotorFailure(1, 0.5, 0.0))
    default = build_config(parse_args([]))
    assert default.battery is not None and not default.battery.sag
    assert default.battery.pack.capacity_mah == 2200.0 and default.motor_failures == ()
