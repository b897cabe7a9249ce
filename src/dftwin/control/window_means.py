"""One-second means of a reading and what it should be, kept over a sliding window.

The follow checks of the control sensors (:mod:`dftwin.control.sensor_validation`:
boost against its expected value, engine speed against the independent pickups;
:mod:`dftwin.safety.gas_pressure_validation`: gas manifold pressure against the
GVU valve) all ask the same question: over the last few seconds, did the
reading move as far as the value it should follow? They answer it on 1 s means
of the pair, which average the sensor and estimate noise down while keeping the
plant's seconds-long moves. This module keeps those means; each check applies
its own thresholds.
"""

from __future__ import annotations

from collections import deque

__all__ = ["PairedMeans"]


class PairedMeans:
    """Means over ``period`` of a (reading, expected) pair, kept as ``(t_end, mean_x, mean_e)``.

    Parameters
    ----------
    period : float, optional
        Averaging period [s] (default 1 s). A mean closes at the first sample at
        least ``period`` after the first sample it holds.

    Attributes
    ----------
    means : collections.deque of tuple of float
        The closed means, oldest first: end time [s], mean reading, mean expected
        value [signal units].
    """

    def __init__(self, period: float = 1.0) -> None:
        self.period = float(period)
        self.means: deque[tuple[float, float, float]] = deque()
        self._sx = 0.0
        self._se = 0.0
        self._n = 0
        self._t0: float | None = None

    def clear(self) -> None:
        """Forget the open mean and every closed one."""
        self._sx = self._se = 0.0
        self._n = 0
        self._t0 = None
        self.means.clear()

    def add(self, t: float, x: float, e: float) -> bool:
        """Add one sample; True when it closed a mean (appended to :attr:`means`).

        Parameters
        ----------
        t : float
            Sample time [s].
        x, e : float
            Reading and expected value [signal units].
        """
        if self._t0 is None:
            self._t0 = t
        self._sx += x
        self._se += e
        self._n += 1
        if t - self._t0 < self.period - 1e-9:
            return False
        self.means.append((t, self._sx / self._n, self._se / self._n))
        self._sx = self._se = 0.0
        self._n = 0
        self._t0 = None
        return True

    def drop_before(self, t_min: float) -> None:
        """Drop closed means that ended before ``t_min`` [s]."""
        m = self.means
        while m and m[0][0] < t_min:
            m.popleft()

    def keep_one_before(self, t_min: float) -> None:
        """Drop closed means so that only the newest one ending at or before ``t_min`` [s] is left of those."""
        m = self.means
        while len(m) > 1 and m[1][0] <= t_min:
            m.popleft()
