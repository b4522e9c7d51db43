"""The flight controllers by name: the one table of names and ``CTRL_TYPE`` values.

Every process reads it: the autopilot builds each entry (``autopilot/control/registry.py`` maps the
name to its factory and parameters) and takes ``--controller`` and ``CTRL_TYPE``'s range and
description from it; the ground station sets ``CTRL_TYPE`` by name and labels and colours runs by
it; the launcher and the benchmarks fly them. ``CTRL_TYPE`` values are fixed by the interface
contract (shared/CONTRACT.md: 0 PID, 1 MPC, 2 LQR, 3 attitude/altitude MPC) and run 0…n−1 without
gaps, since the parameter is checked as a range.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ControllerInfo:
    """One controller as every process knows it."""

    name: str  # ``--controller`` value and summary.json ``controller`` (lower case)
    ctrl_type: int  # its CTRL_TYPE value
    label: str  # report column and plot legend
    color: str  # matplotlib colour of its runs in plots
    description: str  # a few words, for help texts and CTRL_TYPE's description


CONTROLLERS: tuple[ControllerInfo, ...] = (
    ControllerInfo("pid", 0, "PID", "tab:orange", "PX4-style PID cascade"),
    ControllerInfo("mpc", 1, "MPC", "tab:blue", "linear position MPC on OSQP, PID fallback"),
    ControllerInfo("lqr", 2, "LQR", "tab:green", "MPC's problem unbounded, closed form, clipped"),
    ControllerInfo("mpc-att", 3, "MPC-att", "tab:red", "PID position loop, attitude/altitude MPC on OSQP"),
)
"""Every registered controller, in CTRL_TYPE order."""

DEFAULT_CONTROLLER = "mpc"
"""What the autopilot flies when ``--controller`` is not given."""

BASELINE_CONTROLLER = "pid"
"""The paper's baseline: reports compare every other controller with it."""

COMPARISON = ("mpc", "pid")
"""The pair ``flystack fly --controller both`` flies, in this order (the paper's comparison)."""

if [c.ctrl_type for c in CONTROLLERS] != list(range(len(CONTROLLERS))):
    raise RuntimeError("flightkit.controllers: CTRL_TYPE values must be 0…n−1 in table order")


class UnknownControllerError(ValueError):
    """A name or CTRL_TYPE value no registered controller has; the message lists the known ones."""


def controller_names() -> tuple[str, ...]:
    """Every registered name, in CTRL_TYPE order."""
    return tuple(c.name for c in CONTROLLERS)


def controller_info(name: str) -> ControllerInfo:
    """The controller called ``name``; :class:`UnknownControllerError` if there is none."""
    for c in CONTROLLERS:
        if c.name == name:
            return c
    raise UnknownControllerError(f"unknown controller {name!r} (known: {', '.join(controller_names())})")


def controller_of_type(ctrl_type: float) -> ControllerInfo:
    """The controller whose CTRL_TYPE is ``ctrl_type``; :class:`UnknownControllerError` if none."""
    for c in CONTROLLERS:
        if c.ctrl_type == ctrl_type:
            return c
    raise UnknownControllerError(f"no controller has CTRL_TYPE {ctrl_type:g}")


def label_of(name: str | None) -> str:
    """The label of controller ``name``; an unregistered name in upper case, None as ``FLIGHT``."""
    for c in CONTROLLERS:
        if c.name == name:
            return c.label
    return (name or "flight").upper()


def ctrl_type_description() -> str:
    """CTRL_TYPE's parameter description: ``0 = PID, 1 = MPC, …``."""
    values = ", ".join(f"{c.ctrl_type} = {c.label}" for c in CONTROLLERS)
    return f"Flight controller: {values}; switchable in flight"
