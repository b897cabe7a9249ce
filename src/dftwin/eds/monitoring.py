"""Intelligent engine monitoring: EC (eq. 4), RD (eq. 5), zones (paper Fig. 4), buffers.

Everything works on numpy arrays over the parameter axis; no pandas, no
per-parameter Python loops in the per-cycle path.
"""

from __future__ import annotations

import numpy as np

#: Zone codes and names (paper Fig. 4).
NORMAL, WARNING, ALARM = 0, 1, 2
ZONE_NAMES = ("normal", "warning", "alarm")

_sum = np.add.reduce  # what ndarray.sum calls, without its Python wrapper


def error_clarification(expected, actual):
    """EC = |ke - ka| / (0.5 (ke + ka)), paper eq. (4) [fraction].

    The denominator is taken in absolute value (a negative mean would flip
    the sign of a quantity that is a magnitude); a zero mean gives inf.
    """
    ke = np.asarray(expected, float)
    ka = np.asarray(actual, float)
    with np.errstate(all="ignore"):
        return np.abs(ke - ka) / np.abs(0.5 * (ke + ka))


def relative_difference(expected, actual):
    """RD = (ka - ke) / ke, paper eq. (5) [fraction]."""
    ke = np.asarray(expected, float)
    ka = np.asarray(actual, float)
    with np.errstate(all="ignore"):
        return (ka - ke) / ke


def zone_of(ec, normal=0.01, warning=0.05):
    """Zone code of each EC: 0 normal (<= normal), 1 warning (<= warning), 2 alarm."""
    ec = np.asarray(ec, float)
    return (ec > normal).astype(np.int8) + (ec > warning).astype(np.int8)


class RingBuffer:
    """Fixed-size ring buffer of rows (``size`` x ``width``) with a fill count.

    ``reset()`` empties it (the rows written since count). Rows are float or
    int arrays; reading helpers reduce over the filled rows only when the
    buffer is not yet full.
    """

    def __init__(self, size: int, width: int, dtype=float, fill=0.0) -> None:
        self.size = max(1, int(size))
        self.data = np.full((self.size, width), fill, dtype=dtype)
        self._fill = fill
        self.pos = 0
        self.count = 0

    def reset(self) -> None:
        self.data[:] = self._fill
        self.pos = 0
        self.count = 0

    def push(self, row) -> None:
        p = self.pos
        self.data[p] = row
        p += 1
        self.pos = p if p < self.size else 0
        self.count += 1

    @property
    def full(self) -> bool:
        return self.count >= self.size

    def rows(self) -> np.ndarray:
        """The filled rows (a view when full)."""
        return self.data if self.count >= self.size else self.data[: self.count]

    def push_mean(self, row) -> np.ndarray:
        """:meth:`push` then :meth:`mean` (one call of the per-cycle path)."""
        p = self.pos
        self.data[p] = row
        p += 1
        self.pos = p if p < self.size else 0
        self.count += 1
        n = self.count if self.count < self.size else self.size
        return _sum(self.data, 0) / n if n == self.size else _sum(self.data[:n], 0) / n

    def mean(self) -> np.ndarray:
        """Mean over the filled rows (NaN in any row gives NaN in that column)."""
        n = min(self.count, self.size)
        if n == 0:
            return np.full(self.data.shape[1], np.nan)
        return _sum(self.data, 0) / n if n == self.size else _sum(self.data[:n], 0) / n


class ZoneRing(RingBuffer):
    """Ring buffer of signed zone rows (int8) that knows how many of its rows are not all zero.

    The healthy steady engine pushes all-zero rows: then no row is copied into a slot that is
    already zero, and "every parameter normal over the whole window" is one integer test.
    """

    def __init__(self, size: int, width: int) -> None:
        super().__init__(size, width, np.int8, 0)
        self._nz = [False] * self.size
        #: Number of rows in the buffer with some non-zero entry.
        self.nonzero_rows = 0

    def reset(self) -> None:
        super().reset()
        self._nz = [False] * self.size
        self.nonzero_rows = 0

    def push(self, row) -> None:
        self.push_row(row, bool(np.count_nonzero(row)))

    def push_row(self, row, nonzero: bool) -> None:
        """Push ``row``; ``nonzero`` must say whether it has a non-zero entry (the caller knows)."""
        p = self.pos
        was = self._nz[p]
        if nonzero or was:
            nonzero = bool(nonzero)
            self.data[p] = row
            self._nz[p] = nonzero
            self.nonzero_rows += int(nonzero) - int(was)
        p += 1
        self.pos = p if p < self.size else 0
        self.count += 1
