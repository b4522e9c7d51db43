"""Figures 2-7 render from logs, and ``gcs report`` compares runs against each other and the paper."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from flightkit.controllers import controller_info
from gcs.cli import main
from gcs.csvlog import COLUMNS, TEXT_COLUMNS, FlightLog, read_flight_csv
from gcs.metrics import METRICS, flight_metrics
from gcs.plots import FIGURES, OTHER_COLORS, Run, color_of, motor_wrench, write_figures
from gcs.report import load_runs, markdown
from gcs.summary import read_summary, write_summary
from tests.unit.gcs.gcs_synthetic import write_run

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("runs")
    return write_run(root / "mpc", "mpc"), write_run(root / "pid", "pid")


def test_a_run_folder_has_summary_and_every_figure(runs: tuple[Path, Path]) -> None:
    mpc, _ = runs
    summary = read_summary(mpc / "summary.json")
    assert summary["result"] == "success" and summary["controller"] == "mpc" and summary["seed"] == 0
    assert summary["metrics"]["takeoff_rise_time_s"] == pytest.approx(2.2, abs=0.05)
    assert summary["sim_duration_s"] > 30 and set(summary["versions"]) >= {"project", "pymavlink"}
    for name in FIGURES:
        assert (mpc / name).read_bytes().startswith(PNG_SIGNATURE)


def test_fig2_reads_u1_to_u4_from_the_motors_through_eq_10(runs: tuple[Path, Path]) -> None:
    # GIVEN the synthetic flight, whose controller asked for 2 % more than eq (10) of its motors gives
    log = read_flight_csv(runs[0] / "telemetry.csv")
    flying = np.isfinite(log.control_wrench()).all(axis=1)
    # THEN the figure's u from the motors is eq (10) of the logged commands, 2 % below the command
    from_motors = motor_wrench(log)[flying]
    assert flying.sum() > 500 and 6.0 < np.median(from_motors[:, 0]) < 10.0  # near hover: m g = 7.85 N
    assert 1.02 * from_motors == pytest.approx(log.control_wrench()[flying], rel=1e-5, abs=1e-5)  # %.6g


def test_figures_render_for_an_empty_log_too(tmp_path: Path, runs: tuple[Path, Path]) -> None:
    (tmp_path / "empty.csv").write_text(",".join(["time_s", "armed", "phase"]) + "\n")
    empty = read_flight_csv(tmp_path / "empty.csv")
    written = write_figures([Run("MPC", empty, 10.0, 5.0)], tmp_path)
    assert [p.name for p in written] == list(FIGURES)
    assert all(p.stat().st_size > 5000 for p in written)


def test_report_compares_mpc_with_pid_and_with_the_papers_claims(
    tmp_path: Path, runs: tuple[Path, Path]
) -> None:
    # GIVEN an MPC run and a PID run (the synthetic PID overshoots and lags)
    # WHEN the report is made
    assert main(["report", str(runs[0]), str(runs[1]), "--out", str(tmp_path / "report")]) == 0
    # THEN it has the tables, the verdicts and the overlaid figures
    text = (tmp_path / "report" / "report.md").read_text()
    assert "| metric | MPC | PID |" in text
    # (crossings interpolated between the 25 Hz truth samples: the synthetic steps give 2.169 / 1.746 s
    # rise and 2.486 / 4.498 s settling in closed form)
    assert "| altitude reached within 4 s (rise time to 95 %) | 2.17 s ✓ | 1.75 s ✓ | holds |" in text
    assert "stable by 5 s (settling into ±2 %) | 2.49 s ✓ | 4.50 s ✓ | holds |" in text
    cross_track = next(line for line in text.splitlines() if "lower steady-state cross-track" in line)
    assert cross_track.endswith("| holds (20% of PID) |")
    for name in FIGURES:
        assert f"]({name})" in text
        assert (tmp_path / "report" / name).read_bytes().startswith(PNG_SIGNATURE)


def test_one_controller_alone_has_no_comparison_claims(runs: tuple[Path, Path]) -> None:
    text = markdown(load_runs([runs[0]]), [])
    assert "lower steady-state" not in text
    assert "(The comparison claims need a PID run and another.)" in text


def test_any_mix_of_controllers_gets_a_column_each_and_a_verdict_against_the_pid(
    runs: tuple[Path, Path], tmp_path: Path
) -> None:
    # GIVEN runs of three controllers, one of them not known to this version (a newer autopilot's)
    other = Path(shutil.copytree(runs[0], tmp_path / "other"))
    summary = read_summary(other / "summary.json")
    summary["controller"] = "newctl"
    write_summary(other / "summary.json", summary)
    # WHEN the report is made THEN each run has its column, and each non-PID run its verdict
    records = load_runs([runs[0], runs[1], other])
    text = markdown(records, [])
    assert "| metric | MPC | PID | NEWCTL |" in text
    cross_track = next(line for line in text.splitlines() if "lower steady-state cross-track" in line)
    assert cross_track.endswith("| MPC: holds (20% of PID); NEWCTL: holds (20% of PID) |")
    # and the plots colour the registered controllers by the registry, the other from the cycle
    colors = [color_of(k, r.run) for k, r in enumerate(records)]
    assert colors == [controller_info("mpc").color, controller_info("pid").color, OTHER_COLORS[2]]


def test_duplicate_controllers_are_told_apart_by_folder(runs: tuple[Path, Path]) -> None:
    assert [r.label for r in load_runs([runs[0], runs[0]])] == ["MPC (mpc)", "MPC (mpc)"]


def test_report_on_a_folder_that_is_not_a_run_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no summary.json (not a fly-square run folder)" in err


@pytest.mark.parametrize(
    ("damage", "expected"),
    [
        (lambda run: (run / "summary.json").write_text("{bad"), "summary.json: unreadable (JSONDecodeError"),
        (lambda run: (run / "telemetry.csv").write_text("a,b\n1,2\n"), "no time_s column"),
        (lambda run: (run / "summary.json").write_text('{"step": {"axis": "north"}}'),
         "a fly-step run (gcs report compares fly-square runs"),
    ],
)
def test_a_damaged_run_folder_is_one_line_and_status_2(
    damage, expected: str, runs: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = Path(shutil.copytree(runs[0], tmp_path / "run"))
    damage(run)
    assert main(["report", str(run), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err


def test_a_log_cut_off_in_its_last_row_reads_without_it(runs: tuple[Path, Path], tmp_path: Path) -> None:
    whole = (runs[0] / "telemetry.csv").read_text()
    cut = tmp_path / "telemetry.csv"
    cut.write_text(whole[: whole.rindex(",", 0, len(whole) - 2)])  # a run killed while writing a row
    assert len(read_flight_csv(cut)) == len(read_flight_csv(runs[0] / "telemetry.csv")) - 1


def test_every_metric_flight_metrics_writes_has_one_row_in_the_report_table() -> None:
    empty = FlightLog({c: np.full(0, "") if c in TEXT_COLUMNS else np.zeros(0) for c in COLUMNS})
    written = list(flight_metrics(empty, 10.0, 5.0))
    tabled = [m.key for m in METRICS]
    assert sorted(tabled) == sorted(written), "a metric without a row in gcs.metrics.METRICS (or a stale row)"
    assert len({m.label for m in METRICS}) == len(METRICS)


def test_the_report_shows_every_metric_of_each_run(runs: tuple[Path, Path]) -> None:
    records = load_runs(list(runs))
    text = markdown(records, [])
    for metric in METRICS:
        row = next((line for line in text.splitlines() if line.startswith(f"| {metric.label} |")), None)
        assert row is not None, metric.key
        cells = row.strip("|").split("|")[1:]
        for record, cell in zip(records, cells, strict=True):
            value = record.metrics[metric.key]
            assert cell.strip() == ("–" if value is None else f"{value:.{metric.digits}f}"), metric.key
    fallbacks = next(line for line in text.splitlines() if line.startswith("| MPC fallbacks"))
    assert fallbacks == "| MPC fallbacks to the PID (steps, total) | 3 | 3 |"  # one every 10 s of ~37 s


def test_a_metric_the_table_does_not_know_is_still_shown_by_its_key(
    runs: tuple[Path, Path], tmp_path: Path
) -> None:
    # GIVEN a run whose summary (from another version) has a metric this one does not define
    folder = tmp_path / "other"
    shutil.copytree(runs[0], folder)
    summary = read_summary(folder / "summary.json")
    summary["metrics"]["future_metric_m"] = 1.23456
    write_summary(folder / "summary.json", summary)
    # THEN the report shows it under its key, blank for the runs without it
    text = markdown(load_runs([folder, runs[1]]), [])
    assert "| `future_metric_m` | 1.235 | – |" in text
