"""The paper's Figures 2–7 from flight logs, one PNG each; several runs (MPC, PID, ...) are overlaid.

Figure 2 is drawn as the paper draws it: the control inputs u1 (N) and u2..u4 (N m) of eq (10),
computed from the motor commands with :class:`flightkit.mixer.Mixer` (the airframe file's b, l, d),
beside each controller's own command; ``rate_setpoints.png`` shows what the position and attitude
loops asked of the rate loop (ATTITUDE_TARGET).

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas: no display, no pyplot
state. Time is seconds of simulated time since arming, angles and rates in degrees. matplotlib is
imported when the first figure is drawn, not with this module: ``gcs fly-square`` imports it at start,
and the vehicle's clock runs (unthrottled, ~10x real time) while the station starts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flightkit.airframe import load_airframe
from flightkit.controllers import CONTROLLERS
from flightkit.mixer import Mixer
from gcs.csvlog import FlightLog
from gcs.metrics import square_corners_ne
from gcs.step_metrics import (
    HOVER_S,
    RISE_FROM,
    RISE_TO,
    SETTLING_BANDS,
    UNITS,
    StepWindow,
    normalised_response,
    response_column,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

OTHER_COLORS = ("tab:gray", "tab:olive", "tab:cyan", "tab:pink")
"""Colours of runs of no registered controller (the registered ones have their own)."""
REFERENCE_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.0}
MARGIN_S = 1.0


def new_figure(**kwargs: Any) -> Figure:
    """An empty :class:`matplotlib.figure.Figure` (constrained layout) with ``kwargs``."""
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kwargs)


@dataclass(frozen=True)
class Run:
    """One flight to draw: a legend label, its log, the square it flew and the controller that flew it."""

    label: str
    log: FlightLog
    side_m: float
    alt_m: float
    controller: str | None = None  # a flightkit.controllers name, or None if not known


def controller_color(index: int, controller: str | None) -> str:
    """The colour of the controller called ``controller`` (flightkit.controllers); any other name or
    None the ``index``-th of a fixed cycle."""
    for c in CONTROLLERS:
        if c.name == controller:
            return c.color
    return OTHER_COLORS[index % len(OTHER_COLORS)]


def color_of(index: int, run: Run) -> str:
    """The colour of the run's controller, others from a fixed cycle (:func:`controller_color`)."""
    return controller_color(index, run.controller)


def flight_window(log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """(row mask, time since arming in s): from 1 s before arming to 1 s after the disarm."""
    t = log.time_s
    armed = np.nonzero(log["armed"] == 1)[0]
    if armed.size == 0:
        return np.ones(len(log), dtype=bool), t - (t[0] if len(t) else 0.0)
    t_arm, t_disarm = t[armed[0]], t[armed[-1]]
    return (t >= t_arm - MARGIN_S) & (t <= t_disarm + MARGIN_S), t - t_arm


def _reference_line(ax: Axes, t: np.ndarray, values: np.ndarray, k: int, runs: Sequence[Run]) -> None:
    """A run's reference: black dashed for a single run, dashed in the run's colour when overlaid."""
    if not np.isfinite(values).any():
        return
    if len(runs) == 1:
        ax.plot(t, values, label="reference", **REFERENCE_STYLE)
    else:
        color = color_of(k, runs[k])
        ax.plot(t, values, color=color, linestyle="--", linewidth=1.0, label=f"{runs[k].label} reference")


def _stacked(
    runs: Sequence[Run],
    title: str,
    rows: Sequence[tuple[str, str, float]],
    references: Sequence[str] = (),
) -> Figure:
    """One subplot per (column, y label, scale) with every run overlaid, and each run's reference."""
    fig = new_figure(figsize=(9, 2.1 * len(rows) + 0.8))
    axes = fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0]
    for k, run in enumerate(runs):
        mask, t = flight_window(run.log)
        for i, (ax, (column, _, scale)) in enumerate(zip(axes, rows, strict=True)):
            ax.plot(t[mask], run.log[column][mask] * scale, color=color_of(k, run), label=run.label)
            if references:
                _reference_line(ax, t[mask], run.log[references[i]][mask] * scale, k, runs)
    for ax, (_, ylabel, _) in zip(axes, rows, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", ncols=4, fontsize="small")
    axes[-1].set_xlabel("time since arming (s)")
    fig.suptitle(title)
    return fig


DEG = float(np.degrees(1.0))


CONTROL_INPUTS = ("u1 thrust (N)", "u2 roll (N m)", "u3 pitch (N m)", "u4 yaw (N m)")
COMMAND_STYLE = {"linestyle": "--", "linewidth": 1.0}


def motor_wrench(log: FlightLog) -> np.ndarray:
    """u1 (N), u2..u4 (N m) of eq (10) from the logged motor commands, (n, 4) (NaN where not logged)."""
    return Mixer(load_airframe()).wrench_of_commands(log.motor_commands())


def control_inputs(runs: Sequence[Run]) -> Figure:
    """Figure 2: control inputs u1..u4 of eq (10) from the motors, beside each controller's command."""
    fig = new_figure(figsize=(9, 2.1 * len(CONTROL_INPUTS) + 0.8))
    axes = fig.subplots(len(CONTROL_INPUTS), 1, sharex=True, squeeze=False)[:, 0]
    for k, run in enumerate(runs):
        mask, t = flight_window(run.log)
        from_motors, command = motor_wrench(run.log)[mask], run.log.control_wrench()[mask]
        color = color_of(k, run)
        for i, ax in enumerate(axes):
            ax.plot(t[mask], from_motors[:, i], color=color, label=f"{run.label}: motors, eq (10)")
            if np.isfinite(command[:, i]).any():
                ax.plot(t[mask], command[:, i], color="black" if len(runs) == 1 else color,
                        label=f"{run.label}: controller's command", **COMMAND_STYLE)
    for ax, ylabel in zip(axes, CONTROL_INPUTS, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", ncols=2, fontsize="small")
    axes[-1].set_xlabel("time since arming (s)")
    fig.suptitle("Control inputs: eq (10) of the motor commands, and the controller's command")
    return fig


def rate_setpoints(runs: Sequence[Run]) -> Figure:
    """ATTITUDE_TARGET: collective thrust and the body-rate setpoints (mpc-att: the rates it plans)."""
    rows = [
        ("sp_thrust_norm", "thrust (0–1)", 1.0),
        ("sp_p_radps", "roll rate sp (°/s)", DEG),
        ("sp_q_radps", "pitch rate sp (°/s)", DEG),
        ("sp_r_radps", "yaw rate sp (°/s)", DEG),
    ]
    return _stacked(runs, "Thrust and body-rate setpoints", rows)


def body_rates(runs: Sequence[Run]) -> Figure:
    """Figure 3: true rotational velocities (body FRD)."""
    rows = [
        ("truth_p_radps", "roll rate p (°/s)", DEG),
        ("truth_q_radps", "pitch rate q (°/s)", DEG),
        ("truth_r_radps", "yaw rate r (°/s)", DEG),
    ]
    return _stacked(runs, "Rotational velocities (truth, body FRD)", rows)


def velocities(runs: Sequence[Run]) -> Figure:
    """Figure 4: true translational velocities (NED) against the reference."""
    rows = [
        ("truth_vn_mps", "north v (m/s)", 1.0),
        ("truth_ve_mps", "east v (m/s)", 1.0),
        ("truth_vd_mps", "down v (m/s)", 1.0),
    ]
    refs = ["ref_vn_mps", "ref_ve_mps", "ref_vd_mps"]
    return _stacked(runs, "Translational velocities (truth, NED)", rows, refs)


def euler_angles(runs: Sequence[Run]) -> Figure:
    """Figure 5: true Euler angles (Z-Y-X)."""
    rows = [
        ("truth_roll_rad", "roll (°)", DEG),
        ("truth_pitch_rad", "pitch (°)", DEG),
        ("truth_yaw_rad", "yaw (°)", DEG),
    ]
    return _stacked(runs, "Euler angles (truth)", rows)


def altitude(runs: Sequence[Run]) -> Figure:
    """Figure 6: true height above the takeoff point, the reference and the target (±5 % band)."""
    fig = new_figure(figsize=(9, 4.2))
    ax = fig.subplots()
    for k, run in enumerate(runs):
        mask, t = flight_window(run.log)
        ax.plot(t[mask], -run.log["truth_d_m"][mask], color=color_of(k, run), label=run.label)
        _reference_line(ax, t[mask], -run.log["ref_d_m"][mask], k, runs)
    if runs:
        alt_m = runs[0].alt_m
        ax.axhspan(0.95 * alt_m, 1.05 * alt_m, color="gray", alpha=0.15, label="target ±5 %")
    ax.set_xlabel("time since arming (s)")
    ax.set_ylabel("altitude above home (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower center", ncols=4, fontsize="small")
    ax.set_title("Altitude (truth)")
    return fig


def path(runs: Sequence[Run]) -> Figure:
    """Figure 7: the horizontal path (truth) over the square reference, north up, east right."""
    fig = new_figure(figsize=(6.4, 6.4))
    ax = fig.subplots()
    if runs:
        corners = square_corners_ne(runs[0].side_m)
        ax.plot(corners[:, 1], corners[:, 0], label="reference square", zorder=3, **REFERENCE_STYLE)
        ax.plot([0.0], [0.0], marker="s", color="black", linestyle="none", label="home")
    for k, run in enumerate(runs):
        mask, _ = flight_window(run.log)
        north, east = run.log["truth_n_m"][mask], run.log["truth_e_m"][mask]
        ax.plot(east, north, color=color_of(k, run), label=run.label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center", fontsize="small")
    ax.set_title("Path over the square (truth)")
    return fig


FIGURES: dict[str, Callable[[Sequence[Run]], Figure]] = {
    "fig2_control_inputs.png": control_inputs,
    "rate_setpoints.png": rate_setpoints,
    "fig3_body_rates.png": body_rates,
    "fig4_velocities.png": velocities,
    "fig5_euler_angles.png": euler_angles,
    "fig6_altitude.png": altitude,
    "fig7_path.png": path,
}


TIME_SERIES_FIGURES = (
    "fig2_control_inputs.png", "fig3_body_rates.png", "fig4_velocities.png", "fig5_euler_angles.png"
)
"""The figures of FIGURES that any flight has (the others show the square)."""
STEP_FIGURE = "step_response.png"
DPI = 110


def write_figures(
    runs: Sequence[Run], out_dir: Path, names: Sequence[str] = tuple(FIGURES), dpi: int = DPI
) -> list[Path]:
    """Draw the figures ``names`` of :data:`FIGURES` (all by default) into ``out_dir``; returns the files
    written."""
    written = []
    for name in names:
        target = out_dir / name
        FIGURES[name](runs).savefig(target, dpi=dpi)
        written.append(target)
    return written


def step_figure(run: Run, window: StepWindow) -> Figure:
    """The step response along its axis from the hover (truth, estimate, reference) over time from the
    step, with the target's ±2 % / ±5 % bands and the 10 % and 90 % levels; below, the true roll/pitch
    rate magnitude and yaw rate."""
    fig = new_figure(figsize=(9, 6.4))
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    log, unit = run.log, UNITS[window.axis]
    t = log.time_s - window.step_s
    shown = (t >= -HOVER_S) & (log.time_s <= window.end_s)
    styles = {"truth": {"color": color_of(0, run)}, "est": {"color": "tab:gray"}, "ref": REFERENCE_STYLE}
    for prefix, label in (("truth", "truth"), ("est", "estimate"), ("ref", "reference")):
        r = normalised_response(log.time_s, log[response_column(prefix, window.axis)], window)
        top.plot(t[shown], r[shown] * window.size, label=label, **styles[prefix])
    for band, alpha in zip(SETTLING_BANDS, (0.25, 0.12), strict=True):
        top.axhspan((1 - band) * window.size, (1 + band) * window.size, color="gray", alpha=alpha,
                    label=f"target ±{band:.0%}")
    for level in (RISE_FROM, RISE_TO):
        top.axhline(level * window.size, color="gray", linewidth=0.6, linestyle=":")
    top.set_ylabel(f"{window.axis} from the hover ({unit})")
    top.legend(loc="lower right", fontsize="small")
    top.set_title(f"Step of {window.size:g} {unit} {window.axis} ({run.label})")
    tilt = np.hypot(log["truth_p_radps"], log["truth_q_radps"]) * DEG
    bottom.plot(t[shown], tilt[shown], color=color_of(0, run), label="roll/pitch rate |(p, q)|")
    bottom.plot(t[shown], np.abs(log["truth_r_radps"][shown]) * DEG, color="tab:gray", label="yaw rate |r|")
    bottom.set_ylabel("truth (°/s)")
    bottom.set_xlabel("time since the step (s)")
    bottom.legend(loc="upper right", fontsize="small")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    return fig


def write_step_figure(run: Run, window: StepWindow, target: Path, dpi: int = DPI) -> Path:
    """Draw :func:`step_figure` into ``target``; returns it."""
    step_figure(run, window).savefig(target, dpi=dpi)
    return target
