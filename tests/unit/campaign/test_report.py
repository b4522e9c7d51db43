"""campaign report: from a campaign folder's rows to report.md and its plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from campaign.__main__ import main
from campaign.flights import plan
from campaign.results import Results, flight_row
from campaign.spec import parse_spec

SPEC = ('name = "r"\ncontrollers = ["mpc", "pid"]\nseeds = { from = 0, count = 6 }\n'
        '[[conditions]]\nname = "nominal"\n[[conditions]]\nname = "heavy"\nsitl = { mass_scale = 1.2 }\n')


@pytest.fixture
def campaign_dir(tmp_path: Path) -> Path:
    """Rows as a campaign leaves them: the MPC at ~0.6 of the PID seed by seed, one flight failed."""
    rng = np.random.default_rng(3)
    results = Results(tmp_path)
    for f in plan(parse_spec(SPEC)):
        base = 0.03 + 0.005 * f.seed
        rmse = base * (0.6 + 0.05 * rng.standard_normal()) if f.controller == "mpc" else base
        metrics = {"est_cross_track_straight_rmse_m": rmse, "cross_track_straight_rmse_m": 2 * rmse,
                   "takeoff_rise_time_s": 1.9, "takeoff_settling_time_2pct_s": 3.0 if f.seed else 6.0}
        failed = (f.condition, f.controller, f.seed) == ("heavy", "pid", 5)
        summary = None if failed else {"sim_duration_s": 58.0, "metrics": metrics}
        status, reason = ("failed", "autopilot exited with code 1 | during the run") if failed else ("ok", "")
        results.add(flight_row(f, status, reason, 8.0, "tcp://w", summary, str(f.run_path)))
    return tmp_path


def test_the_report_pairs_seeds_gives_intervals_pass_rates_and_failures(
    campaign_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(campaign_dir)]) == 0
    text = (campaign_dir / "report.md").read_text()
    assert "24 flights: 23 ok, 1 failed, 0 timed out" in text
    # the MPC/PID ratio seed by seed, near 0.6, with its interval and the seeds both flew
    lines = text.splitlines()
    nominal = next(line for line in lines if line.startswith("| cross-track RMSE, straight legs, on "))
    assert "0.6" in nominal.split("|")[-2] and "[" in nominal and "(n 6)" in nominal
    heavy_row = next(line for line in lines if line.startswith("| heavy |"))
    assert "(n 5)" in heavy_row  # the failed PID flight of seed 5 pairs with nothing
    assert "| stable by 5 s (inside ±2 %) | nominal | 5/6 (83 %) | 5/6 (83 %) |" in text
    assert "6/6 seeds" in text  # the MPC below the PID in every nominal seed
    assert "| heavy | pid | 5 | failed | autopilot exited with code 1 / during the run |" in text
    assert "Settings: `sitl.mass_scale` = 1.2." in text
    for png in ("dist_nominal.png", "cdf_nominal.png", "dist_heavy.png", "cdf_heavy.png", "ratios.png"):
        assert (campaign_dir / png).stat().st_size > 0 and f"({png})" in text


def test_a_folder_without_results_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["report", str(tmp_path)])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"campaign: error: {tmp_path}: no results.parquet")


def test_a_step_campaign_heads_its_report_with_the_settling_time_and_its_claims(tmp_path: Path) -> None:
    # GIVEN rows of step flights (fly-step's metrics, no square): the LQR settles faster than the PID
    spec = ('name = "s"\ncontrollers = ["lqr", "pid"]\nseeds = { from = 2000, count = 4 }\n[mission]\n'
            'command = "fly-step"\n[[conditions]]\nname = "north"\n')
    results = Results(tmp_path)
    for f in plan(parse_spec(spec)):
        settle_s = (0.8 if f.controller == "lqr" else 1.6) + 0.01 * (f.seed - 2000)
        metrics = {"step_settling_time_5pct_s": settle_s + 0.2, "est_step_settling_time_5pct_s": settle_s,
                   "step_rise_time_s": 0.5, "est_step_rise_time_s": 0.5}
        results.add(flight_row(f, "ok", "", 8.0, "tcp://w", {"metrics": metrics}, str(f.run_path)))
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    # THEN the headline is the settling time, the step claims are rated and the square's are left out
    assert "## Step response: settling time ±5 % (s)" in text and "Robustness" not in text
    assert "| stable within 1 s of a step (inside ±5 %, estimate) | north | 4/4 (100 %) | 0/4 (0 %) |" in text
    assert "| step settling time ±5 %, on the estimate (s) |" in text
    assert "altitude reached within 4 s" not in text
    assert "4/4 seeds" in text  # the LQR below the PID in every seed
