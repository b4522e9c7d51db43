"""The tuner's search spaces, scores and choices (its flights are tests/e2e/test_tune.py's)."""

from __future__ import annotations

from pathlib import Path

import optuna
import pytest

from bench.tune import (
    FAILED_RATE_DPS,
    FAILED_RMSE_M,
    SPACES,
    best_for_weight,
    defaults,
    load_space,
    objectives,
)


def test_every_shipped_space_is_within_the_parameters_ranges() -> None:
    for path in set(SPACES.values()):
        assert load_space(path)


def test_the_first_trial_is_the_shipped_defaults_clipped_into_the_space(tmp_path: Path) -> None:
    path = tmp_path / "space.toml"
    path.write_text("MPC_XY_P = { low = 0.5, high = 5.0 }\nMPC_XY_VEL_P_ACC = { low = 5.0, high = 9.0 }\n")
    assert defaults(load_space(path)) == {"MPC_XY_P": 1.5, "MPC_XY_VEL_P_ACC": 5.0}  # 4.0 is below the range


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("NO_SUCH = { low = 1, high = 2 }\n", "NO_SUCH: unknown parameter"),
        ("MPC_XY_P = { low = 1, high = 50 }\n", "not within its range [0, 5]"),
        ("MPC_XY_P = { low = 0, high = 2, log = true }\n", "a log range needs low > 0"),
        ("MPC_XY_P = { low = 1 }\n", "expected { low = L, high = H"),
        ("", "no parameters"),
    ],
)
def test_a_bad_space_names_the_key(tmp_path: Path, text: str, words: str) -> None:
    path = tmp_path / "space.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("{", r"\{")):
        load_space(path)


def test_a_failed_flight_scores_the_penalty() -> None:
    ok = {"status": "ok", "cross_track_straight_rmse_m": 0.1, "tilt_rate_straight_rms_dps": 6.0}
    failed = {"status": "timeout", "cross_track_straight_rmse_m": None, "tilt_rate_straight_rms_dps": None}
    assert objectives([ok, failed]) == pytest.approx(((0.1 + FAILED_RMSE_M) / 2, (6.0 + FAILED_RATE_DPS) / 2))


def test_the_weight_moves_the_choice_along_the_front() -> None:
    study = optuna.create_study(directions=["minimize", "minimize"])
    for values in ((0.05, 12.0), (0.07, 6.0), (0.20, 2.0)):
        study.add_trial(optuna.trial.create_trial(values=list(values)))
    assert [best_for_weight(study.trials, w).values for w in (0.0, 0.005, 0.1)] == [
        [0.05, 12.0], [0.07, 6.0], [0.20, 2.0]]
