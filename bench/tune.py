"""One tuner for every controller: optuna proposes parameter sets, each scored by a small campaign.

    python -m bench.tune --controller pid [--trials 30] [--spec bench/campaigns/tuning.toml]
                         [--space bench/tuning/pid.toml] [--weights 0,0.002,0.005,0.01]
                         [--out bench/out/tune/pid] [--workers N | --scheduler tcp://HOST:PORT]

Every controller gets the same budget: ``--trials`` parameter sets × the flights of the tuning spec
(its seeds must be training seeds, 1000-1999; its controllers are replaced by the trial's). A trial's
flights are rows of ``OUT/results.parquet`` like any campaign's (a rerun flies only what has no row;
the study lives in ``OUT/study.db`` and a rerun continues it up to ``--trials``).

Each trial has two objectives, both means over its flights and both on truth or on what the
controller commanded, never on the estimate: the straight-leg cross-track RMSE (m) and the
roll/pitch rate RMS on the straight legs (°/s, the control activity). A flight that is not ``ok``
scores :data:`FAILED_RMSE_M` and :data:`FAILED_RATE_DPS`. Trial 0 is the shipped defaults; then
optuna's multi-objective TPE (seeded) searches the front of the two, so each controller has a front,
not a point. For each weight ``w`` of ``--weights`` the trial of least ``rmse + w × rate`` is written
as ``bench/tuned/<controller>-w<w>.params`` (QGroundControl's format: ``autopilot --params`` and a
campaign's ``params_file`` take it), and ``OUT/front.md`` lists the front.

The search space of a controller is a TOML file of ``NAME = { low = L, high = H, log = true }``
(:data:`SPACES`; ``--space`` for another), each bound within the parameter's own range.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna

from campaign import runner
from campaign.flights import plan
from campaign.results import TABLE, read_rows
from campaign.spec import CampaignSpec, ControllerSpec, SpecError, load_spec
from flightkit.cli import OneLineArgumentParser, fail
from flightkit.controllers import controller_names
from flightkit.param_file import write_param_file
from launcher.params import param_spec

BENCH_DIR = Path(__file__).resolve().parent
TUNED_DIR = BENCH_DIR / "tuned"
SPACE_DIR = BENCH_DIR / "tuning"
DEFAULT_SPEC = BENCH_DIR / "campaigns" / "tuning.toml"
SPACES = {"pid": SPACE_DIR / "pid.toml", "mpc": SPACE_DIR / "lmpc.toml", "lqr": SPACE_DIR / "lmpc.toml"}
"""Each controller's search space; the MPC and the LQR share one (one problem, with and without bounds)."""
TRAINING_SEEDS = range(1000, 2000)
"""Seeds a tuner may fly (0-999: tests and examples; 2000 and up: evaluation only)."""

RMSE_METRIC = "cross_track_straight_rmse_m"
RATE_METRIC = "tilt_rate_straight_rms_dps"
FAILED_RMSE_M = 1.0
"""Score of a flight that is not ok, on the RMSE axis (m): ten times a poor flight's."""
FAILED_RATE_DPS = 100.0
"""Score of a flight that is not ok, on the activity axis (°/s)."""
SAMPLER_SEED = 0
STARTUP_TRIALS = 4
"""Random trials after the defaults before TPE models the front (optuna's default is 10: most of a
small budget)."""
DEFAULT_WEIGHTS = (0.0, 0.002, 0.005, 0.01)
PROG = "python -m bench.tune"


@dataclass(frozen=True)
class Dimension:
    """One tuned parameter: its range and whether it is searched on a log scale."""

    name: str
    low: float
    high: float
    log: bool
    is_int: bool
    default: float
    """The autopilot's own value, clipped into [low, high]: trial 0."""


def load_space(path: Path) -> tuple[Dimension, ...]:
    """The search space in ``path``; ValueError naming the key if a bound is outside the parameter's range."""
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    dims = []
    for name, table in raw.items():
        spec = param_spec(name)
        if spec is None:
            raise ValueError(f"{path}: {name}: unknown parameter")
        if not isinstance(table, dict) or not {"low", "high"} <= set(table) <= {"low", "high", "log"}:
            raise ValueError(f"{path}: {name}: expected {{ low = L, high = H, log = true|false }}")
        low, high, log = float(table["low"]), float(table["high"]), bool(table.get("log", False))
        if not spec.min_value <= low < high <= spec.max_value:
            raise ValueError(f"{path}: {name}: [{low:g}, {high:g}] not within its range "
                             f"[{spec.min_value:g}, {spec.max_value:g}]")
        if log and low <= 0.0:
            raise ValueError(f"{path}: {name}: a log range needs low > 0")
        default = min(max(float(spec.default), low), high)
        dims.append(Dimension(name, low, high, log, spec.param_type == "INT32", default))
    if not dims:
        raise ValueError(f"{path}: no parameters")
    return tuple(dims)


def defaults(space: tuple[Dimension, ...]) -> dict[str, float]:
    """The autopilot's default of each dimension, clipped into its search range."""
    return {d.name: d.default for d in space}


def trial_params(trial: optuna.trial.BaseTrial, space: tuple[Dimension, ...]) -> dict[str, float]:
    """The parameter set ``trial`` proposes."""
    return {
        d.name: float(trial.suggest_int(d.name, int(d.low), int(d.high), log=d.log)) if d.is_int
        else trial.suggest_float(d.name, d.low, d.high, log=d.log)
        for d in space
    }


def objectives(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """(mean RMSE m, mean roll/pitch rate RMS °/s) of a trial's flights; failed flights at the penalty."""
    rmse, rate = [], []
    for row in rows:
        ok = row["status"] == "ok" and all(
            isinstance(row.get(m), float) and math.isfinite(row[m]) for m in (RMSE_METRIC, RATE_METRIC))
        rmse.append(row[RMSE_METRIC] if ok else FAILED_RMSE_M)
        rate.append(row[RATE_METRIC] if ok else FAILED_RATE_DPS)
    return sum(rmse) / len(rmse), sum(rate) / len(rate)


def complete(trials: list[optuna.trial.FrozenTrial]) -> list[optuna.trial.FrozenTrial]:
    """The trials that were flown and scored."""
    return [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]


def best_for_weight(trials: list[optuna.trial.FrozenTrial], weight: float) -> optuna.trial.FrozenTrial:
    """The complete trial of least ``rmse + weight × rate``."""
    return min(complete(trials), key=lambda t: (t.values[0] + weight * t.values[1], t.number))


def _check_seeds(spec: CampaignSpec, path: Path) -> None:
    outside = [s for s in spec.seeds if s not in TRAINING_SEEDS]
    if outside:
        fail(PROG, f"{path}: seeds {outside[:3]} are not training seeds "
                   f"({TRAINING_SEEDS.start}-{TRAINING_SEEDS.stop - 1}); the tuner never flies others")


def _weights(text: str) -> tuple[float, ...]:
    try:
        weights = tuple(float(w) for w in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None
    if any(not math.isfinite(w) or w < 0.0 for w in weights):
        raise argparse.ArgumentTypeError(f"{text!r}: weights must be finite and >= 0")
    return weights


def _positive_int(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive integer")
    return int(text)


def build_parser() -> OneLineArgumentParser:
    """The command line."""
    p = OneLineArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--controller", required=True, choices=controller_names(), help="controller to tune")
    p.add_argument("--trials", type=_positive_int, default=30, help="parameter sets in all (30)")
    p.add_argument("--spec", type=Path, default=DEFAULT_SPEC, help="tuning campaign spec")
    p.add_argument("--space", type=Path, help="search space (default: the controller's in bench/tuning/)")
    p.add_argument("--weights", type=_weights, default=DEFAULT_WEIGHTS,
                   help="weights of the activity (m per °/s) a tuned set is chosen for (0,0.002,0.005,0.01)")
    p.add_argument("--out", type=Path, help="study and flights (bench/out/tune/<controller>)")
    p.add_argument("--tuned-dir", type=Path, default=TUNED_DIR, help="where .params files go (bench/tuned)")
    p.add_argument("--workers", type=_positive_int, help="local Dask workers (one per CPU)")
    p.add_argument("--scheduler", help="a running Dask scheduler, tcp://HOST:PORT")
    return p


def _front_table(trials: list[optuna.trial.FrozenTrial], space: tuple[Dimension, ...]) -> str:
    names = [d.name for d in space]
    lines = ["| trial | RMSE (m) | rate RMS (°/s) | " + " | ".join(names) + " |",
             "|" + "---|" * (3 + len(names))]
    for t in sorted(trials, key=lambda t: t.values[0]):
        cells = [f"{t.params[n]:.4g}" for n in names]
        lines.append(f"| {t.number} | {t.values[0]:.4f} | {t.values[1]:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def fly_trials(study: optuna.Study, client: Any, base: CampaignSpec, space: tuple[Dimension, ...],
               controller: str, out: Path, trials: int) -> None:
    """Ask, fly and tell until ``study`` has ``trials`` complete trials (their flights: rows in ``out``)."""
    while len(complete(study.trials)) < trials:
        trial = study.ask()
        params = trial_params(trial, space)
        name = f"{controller}-trial{trial.number:03d}"
        column = ControllerSpec(name, controller, None, tuple(sorted(params.items())))
        spec = dataclasses.replace(base, name=f"tune-{controller}", controllers=(column,))
        runner.run(client, spec, plan(spec), out)
        values = objectives([r for r in read_rows(out / TABLE) if r["controller"] == name])
        study.tell(trial, values)
        print(f"{PROG}: trial {trial.number}: RMSE {values[0]:.4f} m, rate {values[1]:.2f} deg/s", flush=True)


def write_tuned(study: optuna.Study, space: tuple[Dimension, ...], controller: str, spec: CampaignSpec,
                weights: tuple[float, ...], tuned_dir: Path) -> list[Path]:
    """One .params file per weight: the trial of least ``rmse + weight × rate``."""
    tuned_dir.mkdir(parents=True, exist_ok=True)
    ints = frozenset(d.name for d in space if d.is_int)
    seeds = f"seeds {spec.seeds[0]}-{spec.seeds[-1]}"
    paths = []
    for weight in weights:
        best = best_for_weight(study.trials, weight)
        path = tuned_dir / f"{controller}-w{weight:g}.params"
        flown = len(complete(study.trials))
        comment = (f"{controller} tuned by bench.tune: trial {best.number} of {flown}, "
                   f"least RMSE + {weight:g} x rate on campaign {spec.name} ({seeds}):\n"
                   f"RMSE {best.values[0]:.4f} m, roll/pitch rate RMS {best.values[1]:.2f} deg/s")
        write_param_file(path, {d.name: best.params[d.name] for d in space}, ints, comment=comment)
        print(f"{PROG}: w={weight:g}: trial {best.number} -> {path}", flush=True)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    """Tune one controller; write its tuned sets and its front."""
    args = build_parser().parse_args(argv)
    space_path = args.space or SPACES.get(args.controller)
    if space_path is None:
        fail(PROG, f"no search space for {args.controller} in bench/tuning/: give --space FILE")
    out = args.out or BENCH_DIR / "out" / "tune" / args.controller
    try:
        space = load_space(space_path)
        base = load_spec(args.spec)
        plan(dataclasses.replace(base, controllers=(ControllerSpec(args.controller, args.controller),)))
    except (ValueError, SpecError) as exc:
        fail(PROG, f"{exc}")
    _check_seeds(base, args.spec)
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)  # multivariate TPE
    study = optuna.create_study(
        study_name=args.controller, storage=f"sqlite:///{out / 'study.db'}", load_if_exists=True,
        directions=["minimize", "minimize"], sampler=optuna.samplers.TPESampler(
            seed=SAMPLER_SEED, n_startup_trials=STARTUP_TRIALS, multivariate=True),
    )
    if not study.trials:
        study.enqueue_trial(defaults(space))  # trial 0: the shipped values
    with runner.connect(args.scheduler, args.workers) as client:
        fly_trials(study, client, base, space, args.controller, out, args.trials)
        flown = len(complete(study.trials))
        (out / "front.md").write_text(
            f"# {args.controller}: the front of {flown} trials on campaign {base.name}\n\n"
            + _front_table(study.best_trials, space) + "\n")
        write_tuned(study, space, args.controller, base, args.weights, args.tuned_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
