"""Standard normal draws for the sensors, fetched from one Generator in batches.

Drawing a batch of rows at once and handing out one row per sample is several times faster than one
small numpy call per sample, and still reproducible: the stream depends only on the seed and on the
(fixed) row width and batch size.
"""

from __future__ import annotations

import numpy as np

BATCH_ROWS = 256


class NormalStream:
    """Rows of ``width`` independent standard normal floats from ``rng``."""

    def __init__(self, rng: np.random.Generator, width: int) -> None:
        self._rng = rng
        self._width = width
        self._rows: list[list[float]] = []
        self._next = 0

    def draw(self) -> list[float]:
        """The next row of ``width`` standard normal floats."""
        if self._next == len(self._rows):
            self._rows = self._rng.standard_normal((BATCH_ROWS, self._width)).tolist()
            self._next = 0
        row = self._rows[self._next]
        self._next += 1
        return row
