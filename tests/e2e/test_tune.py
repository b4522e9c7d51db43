"""End to end: the tuner flies its trials as campaign flights on a LocalCluster and writes .params files
the autopilot reads; a rerun flies nothing more; seeds outside the training range are refused."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest

from bench.tune import load_space, main
from campaign.results import TABLE
from flightkit.param_file import read_param_file

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(900)]
SPEC = """name = "tiny-tuning"
timeout_s = 240
controllers = ["pid"]
seeds = [1000]
[mission]
side = 4
alt = 2
"""
SPACE = "MPC_XY_P = { low = 0.8, high = 2.5, log = true }\nMPC_Z_VEL_I_ACC = { low = 1.0, high = 5.0 }\n"


def test_two_trials_fly_score_and_leave_a_tuned_set_per_weight(tmp_path: Path) -> None:
    # GIVEN a one-seed tuning spec and a two-parameter space
    spec, space = tmp_path / "tuning.toml", tmp_path / "space.toml"
    spec.write_text(SPEC)
    space.write_text(SPACE)
    out, tuned = tmp_path / "out", tmp_path / "tuned"
    argv = ["--controller", "pid", "--trials", "2", "--spec", str(spec), "--space", str(space),
            "--weights", "0,0.01", "--out", str(out), "--tuned-dir", str(tuned), "--workers", "1"]
    # WHEN the tuner runs
    assert main(argv) == 0
    # THEN each trial flew its seed as a campaign row, with its own parameters
    rows = pq.read_table(out / TABLE).to_pylist()
    assert sorted(r["controller"] for r in rows) == ["pid-trial000", "pid-trial001"]
    assert all(r["status"] == "ok" and r["seed"] == 1000 for r in rows), rows
    # AND a tuned set per weight, inside the space, readable as the autopilot reads --params
    bounds = {d.name: (d.low, d.high) for d in load_space(space)}
    for weight in ("0", "0.01"):
        values = read_param_file(tuned / f"pid-w{weight}.params")
        assert set(values) == set(bounds)
        assert all(bounds[n][0] <= v <= bounds[n][1] for n, v in values.items())
    assert "| trial | RMSE (m)" in (out / "front.md").read_text()
    # AND a rerun with the same budget flies nothing
    assert main(argv) == 0
    assert len(pq.read_table(out / TABLE)) == 2


def test_evaluation_seeds_are_refused_before_any_flight(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "tuning.toml"
    spec.write_text(SPEC.replace("seeds = [1000]", "seeds = [2000]"))
    with pytest.raises(SystemExit) as exit_:
        main(["--controller", "pid", "--spec", str(spec), "--out", str(tmp_path / "out")])
    assert exit_.value.code == 2
    assert "seeds [2000] are not training seeds (1000-1999)" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
