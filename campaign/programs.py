"""What the stack's programs accept, asked of their own command lines and parameter store.

A campaign checks every flight before the first one flies, and never keeps its own list of what
``sitl``, ``autopilot`` and ``gcs`` take: a new plant flag, mission option or parameter is accepted
here the moment the program accepts it (controller names are flightkit.controllers').
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
from collections.abc import Callable, Sequence
from functools import cache
from typing import Any

from autopilot.__main__ import build_parser as autopilot_parser
from gcs.cli import build_parser as gcs_parser
from sitl.__main__ import build_parser as sitl_parser


class ArgumentsRefused(ValueError):
    """A program's parser refused a command line; the message is its reason, one line."""


def _parsed(parse: Callable[[list[str]], argparse.Namespace], argv: list[str]) -> argparse.Namespace:
    """``parse(argv)``, its one-line error (``prog: error: REASON (see prog --help)``) as ArgumentsRefused."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return parse(argv)
    except SystemExit:
        line = err.getvalue().strip().splitlines()[-1] if err.getvalue().strip() else "refused"
        line = re.sub(r"^.*?: error: ", "", line)
        raise ArgumentsRefused(re.sub(r" \(see .* --help\)$", "", line)) from None


def _option(parser: argparse.ArgumentParser, flag: str) -> argparse.Action | None:
    return next((a for a in parser._actions if flag in a.option_strings), None)


def _options(parser: argparse.ArgumentParser) -> frozenset[str]:
    return frozenset(s for a in parser._actions for s in a.option_strings)


@cache
def sitl_options() -> frozenset[str]:
    """Every option ``sitl`` takes, spelt out (argparse would also take a prefix: a campaign does not)."""
    return _options(sitl_parser())


@cache
def gcs_options(command: str) -> frozenset[str] | None:
    """Every option of ``gcs COMMAND``, spelt out; None if gcs has no such command."""
    sub = next(a for a in gcs_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return _options(sub.choices[command]) if command in sub.choices else None


def autopilot_option(flag: str) -> bool:
    """True if ``autopilot`` takes the option ``flag`` (e.g. ``--params``)."""
    return _option(autopilot_parser(), flag) is not None


def parse_sitl(argv: Sequence[str]) -> dict[str, Any]:
    """Every value the plant would run with for ``sitl ARGV`` (defaults included), by option name."""
    return vars(_parsed(sitl_parser().parse_args, list(argv)))


def parse_gcs(argv: Sequence[str]) -> argparse.Namespace:
    """``gcs ARGV`` as the ground station parses it."""
    return _parsed(gcs_parser().parse_args, list(argv))
