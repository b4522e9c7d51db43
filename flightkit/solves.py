"""The online solvers' steps on the wire: which kinds of constraint were active, solve time, iterations.

Every step of a controller's online solver (the position MPC and the LQR at 50 Hz, ``mpc-att``'s
attitude MPC at 250 Hz) is one :class:`SolveReport`. The autopilot sends them all, in order, in
DEBUG_FLOAT_ARRAY messages named :data:`SOLVES_ARRAY_NAME` (docs/mavlink.md); a ground station
decodes them with :func:`decode` and can count exactly what share of a flight's steps had each kind
active, and the distribution of solve times. One definition here for both ends.

One message: ``array_id`` = the solver's controller (CTRL_TYPE), ``time_usec`` = the last step's
simulated time, ``data[0]`` = the number of steps n (≤ :data:`REPORTS_PER_MESSAGE`), ``data[1]`` = the
index of its first step in the autopilot's count of solver steps since it started (modulo 2²⁴, so a
station can tell steps it did not hear), then n triples: solve time (µs, wall clock; 0 if no solve
ran), iterations, flags (bit i: :data:`CONSTRAINT_KINDS` ``[i]`` active; bit :data:`NO_ANSWER_BIT`: the
step had no usable answer and the fallback flew it). Unused entries are 0.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from flightkit.transport import mavlink

CONSTRAINT_KINDS: tuple[str, ...] = ("thrust", "tilt", "du", "rate", "motor")
"""Every kind of constraint a solver reports, in bit order:

- ``thrust``: the collective thrust bound (position MPC and LQR: the vertical acceleration box;
  ``mpc-att``: MPC_THR_MIN / MPC_THR_MAX);
- ``tilt``: the tilt limit (position MPC and LQR: the horizontal acceleration box; ``mpc-att``: roll and
  pitch within MPC_TILTMAX_AIR);
- ``du``: the bound on the horizontal command's change, the body-rate bound of the position MPC (and
  the LQR's clip of it);
- ``rate``: the body rates within MC_*RATE_MAX (``mpc-att``);
- ``motor``: a motor at MOT_CMD_MIN or MOT_CMD_MAX (``mpc-att``).

For an MPC a kind is active when a row of that kind holds a non-zero multiplier anywhere in the
horizon of the solution flown; for the LQR, when its clip of that kind changed the command."""

SOLVES_ARRAY_NAME = "MPC_SOLVES"
"""The DEBUG_FLOAT_ARRAY name of the solver steps."""

REPORTS_PER_MESSAGE = 18
"""Steps per message: 2 header entries + 3 per step fill 56 of DEBUG_FLOAT_ARRAY's 58."""

NO_ANSWER_BIT = len(CONSTRAINT_KINDS)
"""The flags bit of a step without a usable answer (the fallback flew it)."""

INDEX_MODULUS = 1 << 24
"""Step indices wrap here (a float32 holds every integer below it)."""

_DATA_FIELDS = 58
_HEADER = 2


@dataclass(frozen=True)
class SolveReport:
    """One step of an online solver."""

    time_us: int  # simulated time of the step
    ctrl_type: int  # the controller whose solver it is (CTRL_TYPE)
    solve_time_s: float  # wall time of its solve (0 if no solve ran: a non-finite input)
    iterations: int
    active: tuple[str, ...]  # kinds of constraint active in the answer flown (names of CONSTRAINT_KINDS)
    answered: bool  # False: no usable answer, the fallback flew the step


@dataclass(frozen=True)
class SolveBatch:
    """One decoded message: its steps and the index of the first in the autopilot's count."""

    first_index: int
    reports: tuple[SolveReport, ...]


def flags_of(active: Iterable[str], answered: bool) -> int:
    """The flags of a step (ValueError for a kind not in :data:`CONSTRAINT_KINDS`)."""
    flags = 0 if answered else 1 << NO_ANSWER_BIT
    for kind in active:
        if kind not in CONSTRAINT_KINDS:
            raise ValueError(f"unknown constraint kind {kind!r} (known: {', '.join(CONSTRAINT_KINDS)})")
        flags |= 1 << CONSTRAINT_KINDS.index(kind)
    return flags


def encode(
    reports: Sequence[SolveReport], first_index: int
) -> list[mavlink.MAVLink_debug_float_array_message]:
    """``reports`` (in order; the first has index ``first_index``) as messages, a new one at each change
    of controller and every :data:`REPORTS_PER_MESSAGE` steps."""
    messages = []
    start = 0
    while start < len(reports):
        ctrl_type = reports[start].ctrl_type
        end = start
        limit = min(len(reports), start + REPORTS_PER_MESSAGE)
        while end < limit and reports[end].ctrl_type == ctrl_type:
            end += 1
        chunk = reports[start:end]
        data = [float(len(chunk)), float((first_index + start) % INDEX_MODULUS)]
        for r in chunk:
            data += [r.solve_time_s * 1e6, float(r.iterations), float(flags_of(r.active, r.answered))]
        data += [0.0] * (_DATA_FIELDS - len(data))
        name = SOLVES_ARRAY_NAME.encode()
        messages.append(mavlink.MAVLink_debug_float_array_message(chunk[-1].time_us, name, ctrl_type, data))
        start = end
    return messages


def decode(msg: mavlink.MAVLink_message) -> SolveBatch | None:
    """The steps of a :data:`SOLVES_ARRAY_NAME` message; None for another DEBUG_FLOAT_ARRAY or a
    malformed one. Each step carries the message's time."""
    if msg.get_type() != "DEBUG_FLOAT_ARRAY" or msg.name != SOLVES_ARRAY_NAME:
        return None
    data = msg.data
    count = int(data[0]) if data[0] == data[0] else -1
    if not 0 <= count <= REPORTS_PER_MESSAGE:
        return None
    reports = []
    for k in range(count):
        solve_us, iterations, flags = data[_HEADER + 3 * k : _HEADER + 3 * k + 3]
        bits = int(flags)
        active = tuple(kind for i, kind in enumerate(CONSTRAINT_KINDS) if bits >> i & 1)
        answered = not bits >> NO_ANSWER_BIT & 1
        reports.append(
            SolveReport(msg.time_usec, msg.array_id, solve_us * 1e-6, int(iterations), active, answered)
        )
    return SolveBatch(int(data[1]), tuple(reports))
