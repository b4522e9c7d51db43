"""The scenario campaigns of bench/campaigns (issue 14): every flight is a plant the sitl builds, on
evaluation seeds, with the model error drawn jointly per seed and the same for every controller."""

from __future__ import annotations

from pathlib import Path

import pytest

from campaign.flights import Flight, plan
from campaign.spec import load_spec
from sitl.__main__ import build_config, parse_args

CAMPAIGNS = Path(__file__).parents[3] / "bench" / "campaigns"
SCENARIOS = ("model_error.toml", "disturbances.toml")
MODEL_ERROR_SCALES = ("mass_scale", "inertia_scale", "thrust_coeff_scale", "torque_coeff_scale",
                      "motor_tau_scale", "motor_max_scale", "drag_scale")


def _flights(name: str) -> list[Flight]:
    return plan(load_spec(CAMPAIGNS / name))


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_scenario_campaign_flies_pid_lqr_and_mpc_on_evaluation_seeds_only(name: str) -> None:
    flights = _flights(name)
    assert {f.controller for f in flights} == {"pid", "lqr", "mpc"}
    assert min(f.seed for f in flights) >= 2000
    for f in flights:  # the plant accepts every flight's flags whole, not only its parser
        build_config(parse_args(["--seed", str(f.seed), *f.sitl_args]))


def test_model_error_is_drawn_jointly_per_seed_within_its_ranges() -> None:
    joint = [f for f in _flights("model_error.toml") if f.condition == "joint"]
    by_seed: dict[int, set[tuple[str, ...]]] = {}
    for f in joint:
        by_seed.setdefault(f.seed, set()).add(f.sitl_args)
    assert all(len(draws) == 1 for draws in by_seed.values())  # every controller meets the seed's plant
    plants = [dict(f.sitl_values) for f in joint if f.controller == "pid"]
    for key in MODEL_ERROR_SCALES:
        values = [p[key] for p in plants]
        assert all(0.8 <= v <= 1.2 for v in values) and len(set(values)) == len(values), key
    offsets = [tuple(float(v) for v in p["cg_offset"].split(",")) for p in plants]
    assert all(abs(x) <= 0.03 and abs(y) <= 0.03 and z == 0.0 for x, y, z in offsets)
    assert len(set(offsets)) == len(offsets)
