"""Steady-state detector of the EDS.

The DD model is steady-state only (paper: "the DD model is not used under
[transient] conditions"), so the EDS judges only when the engine is steady:

* the demanded load (within a tolerance) and the mode have not changed for the
  whole window, and
* the relative spread ``(max - min) / |mean|`` over the window of each
  moving-averaged key reading (brake power, engine speed, boost, T/C speed by
  default) is below a threshold.

The window restarts on a load or mode change and whenever the EDS acts (a
correction factor step-changes a reading), via :meth:`SteadyDetector.restart`.
A key reading that is NaN (failed) is ignored by the spread test.
"""

from __future__ import annotations

import math
from operator import le as _le

import numpy as np

from .monitoring import RingBuffer

_max, _min, _sum = np.maximum.reduce, np.minimum.reduce, np.add.reduce


class SteadyDetector:
    """Sliding-window steady-state test.

    Parameters
    ----------
    cycles : int
        Window length in EDS cycles.
    spread : float or sequence of float
        Maximum relative spread of every key reading over the window [fraction]
        (one value, or one per key).
    load_tolerance : float
        A demanded-load change larger than this restarts the window [% MCR].
    keys : sequence of str
        Names of the key readings (for messages).
    scale : float or sequence of float
        Per key: the spread is taken relative to ``max(|mean|, scale)``.
    """

    def __init__(self, cycles: int, spread, load_tolerance: float, keys, scale=0.0) -> None:
        self.keys = tuple(keys)
        self.buf = RingBuffer(cycles, max(1, len(self.keys)), float, math.nan)
        self.spread = np.broadcast_to(np.asarray(spread, float), (max(1, len(self.keys)),)).copy()
        self._inv = 1.0 / self.buf.size
        self.scale = np.broadcast_to(np.asarray(scale, float), self.spread.shape).copy()
        self.load_tolerance = float(load_tolerance)
        self.load = math.nan
        self.mode: int | None = None
        self.steady = False
        #: True when the last :meth:`update` restarted the window (load or mode change).
        self.restarted = False
        #: Engine time of the last load or mode change (or start).
        self.demand_since = math.nan
        #: Why the window last restarted or was violated (for the transient event).
        self.reason = "start"
        # the proof path (see _provably_steady): bounds of the window's max / min per key from the block
        # of `cycles` pushes before (its max / min, once per block) and the block being filled, in Python
        # floats; the window mean is bounded by them
        self._spread_list = self.spread.tolist()
        # computed mean of n values in [lo, hi] (0 < lo): >= lo (1 - (n + 1) u), u = 2**-53, whatever the
        # order of the sum; a factor 4 to spare (and the rounding of lo x factor)
        self._mean_factor = 1.0 - 4.0 * (self.buf.size + 2) * 2.0**-53
        self._scale_list = self.scale.tolist()
        self._reset_track()

    def restart(self, reason: str) -> None:
        """Start the window again (after an action, a load or mode change)."""
        self.buf.reset()
        self._reset_track()
        self.steady = False
        self.reason = reason

    def _reset_track(self) -> None:
        k = self.spread.shape[0]
        self._hi = [-math.inf] * k  # max / min per key over the last complete block and the block being filled
        self._lo = [math.inf] * k
        self._prev_bad = True       # no complete block before (or it held a NaN): no proof
        self._cur_bad = False       # the block being filled holds a NaN
        self._key_pass = [False] * k  # per key: the spread test passes against the bounds _hi / _lo
        self._n_fail = k              # keys whose test against the bounds fails

    def update(self, t: float, load: float, mode: int, keys: np.ndarray) -> bool:
        """Push one cycle at engine time ``t``; True when the engine is steady now."""
        self.restarted = False
        if mode != self.mode or not abs(load - self.load) <= self.load_tolerance:
            if self.mode is None:
                reason = "start"
            elif mode != self.mode:
                reason = "mode change"
            else:
                reason = "load change"
            self.load, self.mode = load, mode
            self.demand_since = t
            self.restart(reason)
            self.restarted = True
        buf = self.buf
        j = buf.pos
        buf.data[j] = keys  # (RingBuffer.push, inline)
        buf.pos = j + 1 if j + 1 < buf.size else 0
        buf.count += 1
        proved = self._provably_steady(j, keys)
        if buf.count < buf.size:  # (not full)
            self.steady = False
            return False
        if proved:
            self.steady = True
            return True
        d = self.buf.data  # (call inside np.errstate(all="ignore") when keys may be NaN)
        # (the ufunc reductions: what d.max / d.min / d.sum call, without their Python wrappers)
        spread = (_max(d, 0) - _min(d, 0)) / np.fmax(np.abs(_sum(d, 0) * self._inv), self.scale)
        bad = spread > self.spread  # NaN (failed key, or a zero mean without scale) counts as fine
        if np.count_nonzero(bad):
            if self.steady or not self.reason.startswith("changing"):
                names = [k for k, b in zip(self.keys, bad) if b]
                self.reason = "changing " + ", ".join(names)
            self.steady = False
            return False
        self.steady = True
        return True

    def _provably_steady(self, j: int, keys: np.ndarray) -> bool:
        """Track bounds of the window's max / min; True when no key's spread can exceed its threshold.

        The test :meth:`update` makes is ``(max - min) / max(|mean|, scale) > spread`` with the mean
        of the window as numpy sums it. The window (the last ``n`` pushes) lies within the last
        complete block of ``n`` pushes (the buffer's slots 0 .. n-1 since the last reset) and the
        block being filled, so ``hi`` / ``lo``, the max / min of those two blocks, bound the window's
        max / min. The computed mean of values in ``[min, max]`` lies in that interval within
        ``(n + 1)`` rounding units (``n`` = window length), so ``max(l (1 - 4 (n + 2) u), scale)``
        with ``l`` the smallest ``|value|`` the interval ``[lo, hi]`` allows is at most the test's
        denominator, ``hi - lo`` is at least the window's ``max - min``, and a spread within the
        threshold against them is within it against the test's own (subtraction and division
        round monotonically): the same result, proved. A NaN in either block, an infinite value
        (its spread is not finite) or a zero denominator: no proof, the test is made as written.
        Per cycle this costs one comparison per key while the reading stays within the bounds.
        ``j`` is the slot the row was pushed into; False while the window is not full."""
        xs = keys.tolist()
        hi, lo = self._hi, self._lo
        if len(xs) != len(hi):
            return False
        # (every key within its bounds: the common steady cycle, two loops in C)
        inside = all(map(_le, lo, xs)) and all(map(_le, xs, hi))
        for i, x in enumerate(() if inside else xs):
            if not lo[i] <= x <= hi[i]:  # beyond the bounds, or NaN
                if x != x:
                    self._cur_bad = True
                else:
                    if x > hi[i]:
                        hi[i] = x
                    if x < lo[i]:
                        lo[i] = x
                    self._retest(i)
        n = self.buf.size
        if j == n - 1:  # a block is complete (the whole buffer): its max / min are the bounds now
            self._prev_bad = self._cur_bad
            self._cur_bad = False
            if not self._prev_bad:
                d = self.buf.data
                self._hi = _max(d, 0).tolist()
                self._lo = _min(d, 0).tolist()
            for i in range(len(xs)):
                self._retest(i)
        return not self._n_fail and self.buf.count >= n and not (self._prev_bad or self._cur_bad)

    def _retest(self, i: int) -> None:
        """The spread test of key ``i`` against its bounds ``hi`` / ``lo`` (see :meth:`_provably_steady`)."""
        mx, mn = self._hi[i], self._lo[i]
        low = mn if mn > 0.0 else (-mx if mx < 0.0 else 0.0)
        den = low * self._mean_factor
        sc = self._scale_list[i]
        if den < sc:
            den = sc
        ok = den > 0.0 and (mx - mn) / den <= self._spread_list[i]
        if ok is not self._key_pass[i]:
            self._key_pass[i] = ok
            self._n_fail += -1 if ok else 1
