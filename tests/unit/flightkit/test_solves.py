"""The solver steps' wire form (DEBUG_FLOAT_ARRAY MPC_SOLVES): what is encoded is decoded, through
pymavlink's own packing, in order, split per controller and per message."""

from __future__ import annotations

import pytest

from flightkit.solves import (
    CONSTRAINT_KINDS,
    REPORTS_PER_MESSAGE,
    SOLVES_ARRAY_NAME,
    SolveReport,
    decode,
    encode,
    flags_of,
)
from flightkit.transport import mavlink


def on_the_wire(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    return mavlink.MAVLink(None).parse_buffer(msg.pack(mavlink.MAVLink(None, srcSystem=1)))[0]


def test_steps_come_back_in_order_split_per_message_and_per_controller() -> None:
    # GIVEN 20 steps of mpc-att (one without an answer) then 3 of the MPC
    att = [
        SolveReport(4000 * k, 3, 1e-4 * (k + 1), k % 7, ("rate", "motor") if k % 2 else (), k != 5)
        for k in range(20)
    ]
    mpc = [SolveReport(100_000 + 20_000 * k, 1, 3e-4, 25, ("tilt", "du"), True) for k in range(3)]
    # WHEN they are encoded from step index 500 and decoded
    messages = [on_the_wire(m) for m in encode(att + mpc, 500)]
    batches = [decode(m) for m in messages]
    # THEN a message holds at most REPORTS_PER_MESSAGE steps of one controller
    assert [len(b.reports) for b in batches] == [REPORTS_PER_MESSAGE, 2, 3]
    assert [m.array_id for m in messages] == [3, 3, 1] and messages[0].name == SOLVES_ARRAY_NAME
    assert [b.first_index for b in batches] == [500, 518, 520]
    heard = [r for b in batches for r in b.reports]
    for sent, got in zip(att + mpc, heard, strict=True):
        in_bit_order = tuple(k for k in CONSTRAINT_KINDS if k in sent.active)
        expected = (sent.ctrl_type, sent.iterations, in_bit_order, sent.answered)
        assert (got.ctrl_type, got.iterations, got.active, got.answered) == expected
        assert got.solve_time_s == pytest.approx(sent.solve_time_s, rel=1e-6)
    # AND each message is stamped with its last step's time
    assert [m.time_usec for m in messages] == [att[17].time_us, att[19].time_us, mpc[2].time_us]
    assert encode([], 0) == []


def test_a_kind_that_is_not_listed_is_refused_and_other_arrays_are_not_decoded() -> None:
    with pytest.raises(ValueError, match="unknown constraint kind 'speed'"):
        flags_of(("speed",), True)
    other = mavlink.MAVLink_debug_float_array_message(0, b"CTRL_U", 1, [1.0] * 58)
    assert decode(on_the_wire(other)) is None
    malformed = mavlink.MAVLink_debug_float_array_message(0, SOLVES_ARRAY_NAME.encode(), 1, [99.0] * 58)
    assert decode(on_the_wire(malformed)) is None
