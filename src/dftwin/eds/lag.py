"""Delay of a sensor against a faster partner reading, judged on the load changes.

A sensor that reads late (a damped transmitter, a clogged impulse line, a slow bus) reads right at
steady state: only a transient shows it. On every load change the EDS records the sensor and a
partner reading that follows the same physics without the delay (the boost pressure and the
turbocharger speed: the compressor's pressure ratio is an algebraic function of its speed and
flow, the charge air receiver adds a few tenths of a second) and fits

    x(t) = a + b y(t - tau) + c y(t - tau)^2

for each ``tau`` from 0 to ``max_lag``. The delay is the ``tau`` of the least residual; it is
significant when that residual is at most ``max_ratio`` of the residual at ``tau = 0`` (the
partner explains the sensor much better shifted than not) and ``tau >= min_lag``. Only load
changes that move both the sensor and the partner by at least ``min_change`` (relative) are judged (see
``data/eds.toml [lag]`` for the values and where they come from).

Between load changes (``interval`` > 0) the monitor also judges the last ``window`` s every
``interval`` s: a delayed control reading makes its own loop oscillate (the EWG controller on a
late boost reading), which moves the partner without any load change. Such a window is judged
only when both readings' 1 s means range over at least ``min_motion`` (relative; beyond a
transmitter's accuracy) and the best shifted fit explains at least ``min_fit`` of the sensor's
variance (R^2), in place of ``min_change``: at constant load the healthy readings are
transmitter noise, which no lag of the partner explains, and a noise-free simulated reading that
settles by parts per million moves by less than ``min_motion``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


def estimate_lag(x, y, dt: float, max_lag: float) -> tuple[float, float] | None:
    """Lag of ``x`` behind ``y`` and the residual ratio of the best shifted fit (:func:`estimate_lag_fit`)."""
    got = estimate_lag_fit(x, y, dt, max_lag)
    return None if got is None else got[:2]


def estimate_lag_fit(x, y, dt: float, max_lag: float) -> tuple[float, float, float] | None:
    """Lag of ``x`` behind ``y`` and the residual ratio of the best shifted fit.

    Parameters
    ----------
    x, y : array_like
        Samples of the sensor and of its partner at a fixed interval (same length).
    dt : float
        Sample interval [s].
    max_lag : float
        Largest lag tried [s].

    Returns
    -------
    tuple of float or None
        ``(tau, ratio, r2)``: the lag of the least residual [s], that residual over the residual
        at zero lag [-] and the share of the variance of ``x`` the best fit explains [-]; None when
        too few samples (fewer than 20 after the largest lag) or not finite.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    k_max = int(round(max_lag / dt))
    n = x.size - k_max
    if n < 20 or x.size != y.size or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return None
    xs = x[k_max:]
    ym, ys = float(y.mean()), float(y.std())
    if not ys > 0.0:
        return None
    z = (y - ym) / ys
    rss = np.empty(k_max + 1)
    ones = np.ones(n)
    for k in range(k_max + 1):
        zz = z[k_max - k: k_max - k + n]
        a = np.column_stack((ones, zz, zz * zz))
        coef = np.linalg.lstsq(a, xs, rcond=None)[0]
        r = xs - a @ coef
        rss[k] = float(r @ r)
    k = int(np.argmin(rss))
    xc = xs - xs.mean()
    sxx = float(xc @ xc)
    r2 = 1.0 - float(rss[k]) / sxx if sxx > 0.0 else 0.0
    return k * dt, (float(rss[k] / rss[0]) if rss[0] > 0.0 else 1.0), r2


def _mean_range(x: np.ndarray, n: int) -> float:
    """Range of the means of ``n`` successive samples, relative to the mean [-] (0 when the mean is 0)."""
    k = x.size // n
    if k < 2:
        return 0.0
    m = x[x.size - k * n:].reshape(k, n).mean(axis=1)
    mu = float(np.mean(m))
    return float(m.max() - m.min()) / abs(mu) if mu != 0.0 and math.isfinite(mu) else 0.0


class LagMonitor:
    """Collects sensor / partner pairs after each load change and judges their lag.

    Parameters
    ----------
    pairs : list of tuple
        ``(sensor index, partner index, sensor name, partner name)`` in the reading array.
    cycle : float
        EDS cycle [s].
    window : float
        Time after a load change recorded and judged [s].
    max_lag, min_lag : float
        Largest lag tried and smallest lag reported [s].
    max_ratio : float
        Largest residual ratio (shifted / unshifted fit) of a significant lag [-].
    min_change : float
        Smallest relative range of the partner over the window for a judgement [-].
    interval : float
        Time between two judgements between load changes [s] (0: judged on load changes only).
    min_fit : float
        Smallest share of the sensor's variance the best shifted fit explains in a window judged
        between load changes [-].
    min_motion : float
        Smallest relative range of the 1 s means of both readings in a window judged between load
        changes [-].
    """

    def __init__(self, pairs, cycle: float, window: float, max_lag: float, min_lag: float, max_ratio: float,
                 min_change: float, interval: float = 0.0, min_fit: float = 0.8, min_motion: float = 0.01) -> None:
        self.pairs = list(pairs)
        self.cycle = float(cycle)
        self.window = float(window)
        self.max_lag = float(max_lag)
        self.min_lag = float(min_lag)
        self.max_ratio = float(max_ratio)
        self.min_change = float(min_change)
        self._since = math.nan
        self._rec: list[list[float]] = [[] for _ in self.pairs]
        self._par: list[list[float]] = [[] for _ in self.pairs]
        # the last max_lag s before a change belong to the fit: the onset of the change identifies the lag
        k = int(round(self.max_lag / self.cycle)) + 1
        self._hist = [deque(maxlen=k) for _ in self.pairs]
        self._open = False
        self._seen = math.nan  # the last load change seen [s]
        self.interval = float(interval)
        self.min_fit = float(min_fit)
        self.min_motion = float(min_motion)
        self._per_s = max(1, int(round(1.0 / self.cycle)))
        self._every = max(1, int(round(self.interval / self.cycle))) if self.interval > 0.0 else 0
        n_long = int(round((self.window + self.max_lag) / self.cycle)) + 1
        self._long = [deque(maxlen=n_long) for _ in self.pairs] if self._every else []
        self._cycles = 0
        #: per pair (sensor index, partner index, its recordings and histories): the per-cycle loop of update
        self._slots = [(i, j, r, p, h, lg) for (i, j, _, _), r, p, h, lg
                       in zip(self.pairs, self._rec, self._par, self._hist, self._long or self._hist)]
        self._closed_t = -math.inf  # end of the last load-change window [s]
        #: Start times of the windows judged between load changes (for the message) [s].
        self.between_changes: set[float] = set()

    def update(self, t: float, v: np.ndarray, load_change_t: float) -> list[tuple[str, str, float, float, float]]:
        """Record one cycle; returns ``(sensor, partner, tau, ratio, change time)`` of each pair judged now.

        ``load_change_t`` is the engine time of the last change of the load the EDS sees [s] (the
        applied load: it changes every cycle of a loading ramp). The window starts at the first
        change after ``max_lag`` s of constant load and lasts ``window`` s, whatever the ramp does."""
        if not self.pairs:
            return []
        out = []
        if math.isfinite(load_change_t) and load_change_t != self._seen:
            # the load moves: a new change when it was still for max_lag s before (the start of a
            # ramp, whose onset identifies the lag); later cycles of the same ramp continue it
            quiet_before = not math.isfinite(self._seen) or load_change_t - self._seen > self.max_lag
            self._seen = load_change_t
            if quiet_before:
                out = self._judge() if self._open else []
                self._since = load_change_t
                self._open = True
                for r, p, h in zip(self._rec, self._par, self._hist):
                    r[:] = [a for a, _ in h]
                    p[:] = [b for _, b in h]
        item = v.item if isinstance(v, np.ndarray) else [float(x) for x in v].__getitem__  # (as float(v[i]))
        opened = self._open
        for i, j, r, p, h, lg in self._slots:
            ab = (item(i), item(j))
            h.append(ab)
            if opened:
                r.append(ab[0])
                p.append(ab[1])
            if self._every:
                lg.append(ab)
        if self._open and t - self._since > self.window - 0.5 * self.cycle:
            out += self._judge()
            self._closed_t = t
        if self._every:
            self._cycles += 1
            # (the whole span judged after the last change of the load: a loading ramp longer than the
            # load-change window ends inside the next span, C2028-0655 healthy: a diesel 40 -> 76 % ramp of 35 s)
            if (not self._open and self._cycles % self._every == 0
                    and t - self._closed_t >= self.window - 1e-9
                    and not (t - self._seen < self.window + self.max_lag - 1e-9)):
                out += self._judge_between(t)
        return out

    def _judge_between(self, t: float) -> list[tuple[str, str, float, float, float]]:
        """Judge the last ``window`` s (and the ``max_lag`` s before) without a load change."""
        out = []
        for (_, _, name, partner), lg in zip(self.pairs, self._long):
            if len(lg) < lg.maxlen:
                continue
            x = np.fromiter((a for a, _ in lg), float, len(lg))
            y = np.fromiter((b for _, b in lg), float, len(lg))
            # both readings must move beyond a transmitter's accuracy (1 s means: the noise averaged out; a
            # noise-free simulated reading settling by 1e-6 is fitted perfectly by any lag, and says nothing)
            if not (_mean_range(x, self._per_s) >= self.min_motion and _mean_range(y, self._per_s) >= self.min_motion):
                continue
            got = estimate_lag_fit(x, y, self.cycle, self.max_lag)
            if got is None or got[2] < self.min_fit:
                continue
            since = round(t - self.window, 6)
            self.between_changes.add(since)
            out.append((name, partner, got[0], got[1], since))
        return out

    def _judge(self) -> list[tuple[str, str, float, float, float]]:
        self._open = False
        out = []
        for (_, _, name, partner), r, p in zip(self.pairs, self._rec, self._par):
            if len(r) < 2:
                r.clear()
                p.clear()
                continue
            y = np.asarray(p)
            x = np.asarray(r)
            m = float(np.mean(y))
            mx = float(np.mean(x))
            # both readings must move with the change (a flat sensor has no onset to be late with)
            if not (math.isfinite(m) and m != 0.0 and (y.max() - y.min()) / abs(m) >= self.min_change
                    and math.isfinite(mx) and mx != 0.0 and (x.max() - x.min()) / abs(mx) >= self.min_change):
                r.clear()
                p.clear()
                continue
            got = estimate_lag(r, p, self.cycle, self.max_lag)
            r.clear()
            p.clear()
            if got is not None:
                out.append((name, partner, got[0], got[1], self._since))
        return out

    def significant(self, tau: float, ratio: float) -> bool:
        """True when a judged lag is a sensor delay."""
        return tau >= self.min_lag - 1e-9 and ratio <= self.max_ratio
