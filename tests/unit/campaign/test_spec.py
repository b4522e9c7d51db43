"""Campaign specs: what a user writes becomes flights, checked by the programs before any flies."""

from __future__ import annotations

from pathlib import Path

import pytest

from campaign.__main__ import main
from campaign.flights import plan
from campaign.spec import SpecError, parse_spec
from flightkit.controllers import controller_names

BASE = """
name = "t"
controllers = ["mpc", "pid"]
seeds = [0, 1, 2]
[mission]
side = 4
"""


def flights_of(text: str):  # type: ignore[no-untyped-def]
    return plan(parse_spec(text))


def test_a_spec_names_every_combination_with_the_campaign_defaults() -> None:
    flights = flights_of(BASE + '[[conditions]]\nname = "nominal"\n[[conditions]]\nname = "heavy"\n'
                         'sitl = { mass_scale = 1.2, wind = "3,0,0" }\nparams = { EKF_TAU_POS = 0 }\n')
    assert len(flights) == 2 * 3 * 2
    heavy = [f for f in flights if f.condition == "heavy" and f.controller == "pid" and f.seed == 1][0]
    assert heavy.sitl_args == ("--mass-scale=1.2", "--wind=3,0,0")
    assert heavy.params == (("EKF_TAU_POS", 0),)
    assert heavy.mission_args == (
        "fly-square", "--start-at=20", "--no-plots", "--side=4", "--controller", "pid", "--seed", "1")
    values = dict(heavy.sitl_values)  # every value the plant runs with, its defaults included
    assert (values["mass_scale"], values["wind"], values["inertia_scale"]) == (1.2, "3.0,0.0,0.0", 1.0)
    assert heavy.run_path == Path("heavy/pid/1")


def test_a_repeatable_flag_is_a_readable_column() -> None:
    flights = flights_of(BASE + '[[conditions]]\nname = "hit"\n'
                         'sitl = { motor_failure = "2:0.7@5", gust_step = "4,0,0@20:3" }\n')
    values = dict(flights[0].sitl_values)
    assert (values["motor_failure"], values["gust_step"]) == ("2,0.7,5.0", "4.0,0.0,0.0,20.0,3.0")
    assert values["payload_change"] == ""  # not used: no entry


def test_seeds_from_count_and_controller_tables() -> None:
    flights = flights_of('name = "t"\nseeds = { from = 5, count = 2 }\n[[controllers]]\nname = "mpc-1x"\n'
                         'controller = "mpc"\nparams = { LMPC_Q_POS_XY = 40 }\n')
    assert [(f.controller, f.controller_type, f.seed, f.params) for f in flights] == [
        ("mpc-1x", "mpc", 5, (("LMPC_Q_POS_XY", 40),)), ("mpc-1x", "mpc", 6, (("LMPC_Q_POS_XY", 40),))]


def test_all_controllers_are_every_registered_one_in_ctrl_type_order() -> None:
    flights = flights_of(BASE.replace('["mpc", "pid"]', '"all"'))
    assert [f.controller for f in flights if f.seed == 0] == list(controller_names())
    assert all(f.controller_type == f.controller for f in flights)


def test_a_drawn_value_is_the_same_for_every_controller_and_again_on_a_rerun() -> None:
    text = BASE + ('[[conditions]]\nname = "random"\nsitl = { mass_scale = { uniform = [0.8, 1.2] }, '
                   'wind = [{ normal = [0, 2], bounds = [-3, 3] }, 0, 0] }\n'
                   'params = { EKF_TAU_POS = { choice = [0, 0.25] } }\n')
    flights = flights_of(text)
    by_seed: dict[int, set] = {}
    for f in flights:
        by_seed.setdefault(f.seed, set()).add((f.sitl_args, f.params))
    assert all(len(draws) == 1 for draws in by_seed.values())  # mpc and pid met the same draw
    assert len({next(iter(d)) for d in by_seed.values()}) == 3  # each seed its own
    assert [f.sitl_args for f in flights_of(text)] == [f.sitl_args for f in flights]
    for f in flights:
        mass = float(f.sitl_args[0].split("=")[1])
        wind_n = float(f.sitl_args[1].split("=")[1].split(",")[0])
        assert 0.8 <= mass <= 1.2 and -3 <= wind_n <= 3


def test_a_changed_setting_changes_the_flights_settings_hash_only() -> None:
    one = {f.key: f.settings_hash for f in flights_of(BASE)}
    other = {f.key: f.settings_hash for f in flights_of(BASE.replace("side = 4", "side = 5"))}
    assert set(one) == set(other) and all(one[k] != other[k] for k in one)
    assert one == {f.key: f.settings_hash for f in flights_of(BASE)}


def test_a_condition_flies_the_mission_with_flags_of_its_own() -> None:
    # GIVEN a step campaign whose conditions each step another axis
    flights = flights_of(
        'name = "t"\ncontrollers = ["pid"]\nseeds = [2000]\n[mission]\ncommand = "fly-step"\nalt = 5\n'
        'size = 2\n[[conditions]]\nname = "north"\n[[conditions]]\nname = "down"\n'
        'mission = { axis = "down", size = -2 }\n'
    )
    args = {f.condition: f.mission_args for f in flights}
    # THEN each flies the spec's flags with its own in their place (a negative value as --flag=value)
    common = ("fly-step", "--start-at=20", "--no-plots", "--alt=5")
    assert args["north"] == (*common, "--size=2", "--controller", "pid", "--seed", "2000")
    assert args["down"] == (*common, "--size=-2", "--axis=down", "--controller", "pid", "--seed", "2000")
    assert flights[0].settings_hash != flights[1].settings_hash


HEAD = 'name = "t"\ncontrollers = ["mpc", "pid"]\nseeds = [0, 1, 2]\n'
COND = HEAD + '[[conditions]]\nname = "a"\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (HEAD.replace('"pid"', '"warp"'),
         "controllers[1]: unknown controller 'warp' (known: pid, mpc"),
        (HEAD.replace('["mpc", "pid"]', '"every"'),
         "controllers: must be 'all' or a non-empty list of names or tables"),
        (HEAD.replace("[0, 1, 2]", "[0, -1]"), "seeds[1]: -1 is not a whole number >= 0"),
        (HEAD.replace("[0, 1, 2]", "{ from = 0 }"), "seeds.count: None is not a whole number >= 0"),
        (HEAD + 'nmae = "x"\n', "nmae: unknown key (expected one of name, timeout_s, controllers, seeds,"),
        (HEAD + "timeout_s = 0\n", "timeout_s: 0 is not a number of seconds > 0"),
        (COND + "sitl = { mass_scal = 1.2 }\n",
         "conditions[0].sitl.mass_scal: sitl has no option --mass-scal"),
        (COND + "sitl = { wind = [1, { uniform = [0, 1] }] }\n",
         "conditions[0].sitl.wind: argument --wind: '"),
        (COND + "sitl = { mass_scale = -1 }\n",
         "conditions[0].sitl.mass_scale: argument --mass-scale: '-1' must"),
        (COND + "sitl = { mass_scale = { uniform = [1.2, 0.8] } }\n",
         "conditions[0].sitl.mass_scale.uniform: needs LOW < HIGH, got [1.2, 0.8]"),
        (COND + "sitl = { mass_scale = { normal = [1, 0.1] } }\n",
         "conditions[0].sitl.mass_scale: a distribution"),
        (COND + "sitl = { mass_scale = { uniform = [-0.5, 0.5] } }\n",
         "conditions[0].sitl.mass_scale: argument --mass-scale: '"),  # a draw the plant refuses
        (COND + "sitl = { seed = 3 }\n", "conditions[0].sitl.seed: set by seeds"),
        (COND + "params = { NO_SUCH = 1 }\n", "conditions[0].params.NO_SUCH: unknown parameter NO_SUCH"),
        (COND + "params = { CTRL_TYPE = 1 }\n", "conditions[0].params.CTRL_TYPE: set by controllers"),
        (HEAD + '[[conditions]]\nname = "a/b"\n', "conditions[0].name: 'a/b' is not a name"),
        (HEAD + "[mission]\nspeed = -2\n", "mission.speed: argument --speed: '-2' must be > 0"),
        (HEAD + '[mission]\ncommand = "status"\n', "mission.command: 'status' is not a gcs fly-* command"),
        (HEAD + '[mission]\nout = "x"\n', "mission.out: set by the campaign"),
        (HEAD + "[mission]\nsid = 4\n", "mission.sid: gcs fly-square has no option --sid"),
        (HEAD + '[mission]\ncommand = "fly-circle"\n', "mission.command: gcs has no command 'fly-circle'"),
        (COND + "mission = { sid = 4 }\n", "conditions[0].mission.sid: gcs fly-square has no option --sid"),
        (COND + "mission = { speed = 0 }\n", "conditions[0].mission.speed: argument --speed: '0' must be"),
        (COND + 'mission = { command = "fly-step" }\n', "conditions[0].mission.command: the command is the"),
        (COND + "mission = { seed = 3 }\n", "conditions[0].mission.seed: set by seeds"),
        (HEAD + '[mission]\ncommand = "fly-step"\n[[conditions]]\nname = "a"\nmission = { axis = "up" }\n',
         "conditions[0].mission.axis: argument --axis: invalid choice: 'up'"),
        ("name = \n", "not TOML: "),
    ],
)
def test_a_bad_spec_is_refused_naming_the_key(text: str, message: str) -> None:
    with pytest.raises(SpecError) as exc:
        plan(parse_spec(text))
    assert str(exc.value).startswith(message) and "\n" not in str(exc.value), str(exc.value)


def test_campaign_run_says_a_spec_error_in_one_line_and_flies_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(COND + "sitl = { mass_scal = 1.2 }\n")  # argparse would take the prefix of --mass-scale
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["run", str(spec), "--out", str(out)])
    assert exc.value.code == 2
    reason = "conditions[0].sitl.mass_scal: sitl has no option --mass-scal"
    assert capsys.readouterr().err == f"campaign: error: {spec}: {reason}\n"
    assert not out.exists()  # nothing flown, nothing written


def test_parse_spec_errors_are_spec_errors() -> None:
    with pytest.raises(SpecError, match=r"^controllers: missing$"):
        parse_spec('name = "t"\nseeds = [0]\n')


@pytest.mark.parametrize("argv", [["run", "x.toml"], ["run", "x.toml", "--out", "d", "--workers", "0"],
                                  ["run", "x.toml", "--out", "d", "--scheduler", "8786"], ["fly"]])
def test_bad_flags_are_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(("campaign: error: ", "campaign run: error: ")), err


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[3] / "bench" / "campaigns").glob("*.toml")),
                         ids=lambda p: p.name)
def test_the_benchmark_campaigns_can_be_flown(path: Path) -> None:
    from campaign.spec import load_spec

    flights = plan(load_spec(path))
    assert flights and all(f.mission_args[0] in ("fly-square", "fly-step") for f in flights)
