"""RepeatLimiter: a few of each message per window, then a count of what was held back."""

from __future__ import annotations

from flightkit.ratelimit import RepeatLimiter, with_held_count


def test_three_per_window_go_through_and_the_next_window_says_how_many_were_held() -> None:
    now_s = [0.0]
    limiter = RepeatLimiter(per_window=3, window_s=1.0, wall_clock=lambda: now_s[0])
    assert [limiter.admit("a") for _ in range(10)] == [0, 0, 0] + [None] * 7
    assert limiter.admit("b") == 0  # another message is not held back by the first
    now_s[0] = 1.0
    assert limiter.admit("a") == 7 and limiter.admit("a") == 0
    assert limiter.held_total == 7


def test_the_table_keeps_only_the_most_recent_keys() -> None:
    limiter = RepeatLimiter(max_keys=4, wall_clock=lambda: 0.0)
    for key in range(1000):
        limiter.admit(key)
    assert len(limiter._windows) == 4


def test_the_count_is_added_only_when_there_is_one() -> None:
    assert with_held_count("refused", 0) == "refused"
    assert with_held_count("refused", 5) == "refused (5 more held back)"
