"""Excess sensor noise: a variance test of each reading's high-pass residual.

A transmitter whose noise grows (a loose connection, a failing amplifier, a
worn pickup) is a sensor failure: its readings must leave the diagnosis. The
test compares, over sliding windows, the variance of the reading's
``order``-th differences with what the sensor's nominal 1-sigma noise ``sigma0`` gives:

* residual ``d[k] = sum_j (-1)^j C(m, j) x[k-j]`` (``m = order``, default 4:
  ``x[k] - 4 x[k-1] + 6 x[k-2] - 4 x[k-3] + x[k-4]``): blind to a polynomial of
  degree < m (a constant, a ramp, a load change's curvature); white noise of std
  s gives it the variance ``C(2m, m) s^2`` (70 s^2 for m = 4). Its power gain
  ``(2 sin(pi f dt))^(2m)`` keeps the white noise (all of it up to the Nyquist
  frequency) and rejects the process: a governor transient at 0.25 Hz sampled at
  10 Hz passes with an amplitude gain of 6e-4 (m = 4) against 0.025 (m = 2), so a
  speed kick of 40 rpm after a sensor offset is no "noise";
* ``q[k] = min(d[k]^2 / (C(2m, m) sigma0^2), c^2)``, clipped at ``c`` (``clip``): a
  step of the process or of a fault onset moves ``m + 1`` residuals only, and
  clipped they add at most ``(m + 1) c^2``;
* over a window of ``N`` residuals, ``S = sum q``. With healthy noise ``q`` has
  the mean ``m1(c)`` and variance ``m2(c) - m1(c)^2`` of a clipped chi-square(1)
  (closed form, :func:`clipped_moments`); successive residuals are correlated
  (``rho_j = (-1)^j C(2m, m - j) / C(2m, m)``), which multiplies the variance of
  the sum by ``kappa = 1 + 2 sum rho_j^2`` (:func:`variance_factor`: 2.63 for m = 4;
  exact for the unclipped squares of a Gaussian moving average);
* ``S`` is compared with the ``1 - alpha`` quantile of the moment-matched
  scaled chi-square (Wilson-Hilferty), ``alpha`` from the stated false-alarm
  rate: ``false_alarms_per_hour`` per sensor, shared by the windows, with one
  test per window every ``check_interval`` s counted as independent (a
  conservative Bonferroni bound: overlapping windows are positively correlated).

The test holds only if ``sigma0`` is the healthy noise of the installation
(``[residuals.noise]``: the noise of the campaign's transmitters): a sensor
quieter than its class loses power, never gains false alarms; a noise-free
(simulated) sensor never fails it.

Example
-------
>>> import numpy as np
>>> t = NoiseVarianceTest(["p"], sigma0=[0.01], cycle=0.1, windows=(10.0,))
>>> rng = np.random.default_rng(0)
>>> for k in range(100):
...     t.push(np.array([3.0 + 0.01 * rng.standard_normal()]))
>>> t.excess().size
0
>>> for k in range(100):
...     t.push(np.array([3.0 + 0.03 * rng.standard_normal()]))
>>> t.excess().tolist()
[0]
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["NoiseVarianceTest", "clipped_moments", "KAPPA", "variance_factor", "upper_quantile",
           "noise_test_from_config", "ProcessNoiseByLoad"]



def variance_factor(order: int) -> float:
    """Variance factor of a sum of squared ``order``-th differences of white noise [-].

    ``1 + 2 sum_j rho_j^2`` with the autocorrelations ``rho_j = (-1)^j C(2m, m - j) / C(2m, m)``
    of the ``m``-th difference (m = 2: 1.944; m = 4: 2.627); the variance of a sum of squares of
    a Gaussian moving average is ``2 sum_ij cov_ij^2``.
    """
    m = int(order)
    c0 = math.comb(2 * m, m)
    return 1.0 + 2.0 * sum((math.comb(2 * m, m - j) / c0) ** 2 for j in range(1, m + 1))


#: Variance factor of a sum of squared second differences (:func:`variance_factor` of 2) [-].
KAPPA = variance_factor(2)


def clipped_moments(c: float) -> tuple[float, float]:
    """First two moments of ``min(u^2, c^2)`` for a standard normal ``u``.

    Parameters
    ----------
    c : float
        Clip level [standard deviations], > 0.

    Returns
    -------
    tuple of float
        ``(E[q], E[q^2])`` [-]; ``(1, 3)`` as ``c`` grows.
    """
    phi = math.exp(-0.5 * c * c) / math.sqrt(2.0 * math.pi)
    p_in = math.erf(c / math.sqrt(2.0))
    p_out = 1.0 - p_in
    m1 = p_in - 2.0 * c * phi + c * c * p_out
    m2 = 3.0 * p_in - 2.0 * phi * (c**3 + 3.0 * c) + c**4 * p_out
    return m1, m2


def _z(alpha: float) -> float:
    """Standard normal upper quantile (bisection on erfc; alpha in (0, 0.5))."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * math.erfc(mid / math.sqrt(2.0)) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def upper_quantile(mean: float, var: float, alpha: float) -> float:
    """Upper ``alpha`` quantile of a sum with ``mean`` and ``var``, as a scaled chi-square.

    The sum is matched to ``g chi2(nu)`` with ``g = var / (2 mean)``, ``nu = 2 mean^2 / var``;
    the chi-square quantile by Wilson-Hilferty (relative error < 1e-3 for nu >= 10).
    """
    g = var / (2.0 * mean)
    nu = 2.0 * mean * mean / var
    z = _z(alpha)
    a = 2.0 / (9.0 * nu)
    return g * nu * (1.0 - a + z * math.sqrt(a)) ** 3


class NoiseVarianceTest:
    """Sliding-window variance test of the readings' order-th differences (module docstring).

    Parameters
    ----------
    names : sequence of str
        The parameter axis.
    sigma0 : sequence of float
        Nominal 1-sigma noise per parameter [signal unit]; 0: not tested.
    cycle : float
        Time between readings [s].
    windows : sequence of float
        Window lengths [s] (each a test).
    false_alarms_per_hour : float
        Stated false-alarm rate per sensor [1/h], shared by the windows.
    check_interval : float
        Time between two tests [s].
    clip : float
        Clip level ``c`` of the normalised residual [standard deviations].
    block : float
        Length of one block of sums [s] (the windows are whole blocks).
    order : int
        Order ``m`` of the difference (2 to 6).
    """

    def __init__(self, names: Sequence[str], sigma0: Sequence[float], cycle: float,
                 windows: Sequence[float] = (10.0, 60.0), false_alarms_per_hour: float = 1e-3,
                 check_interval: float = 1.0, clip: float = 4.0, block: float = 1.0, order: int = 4) -> None:
        self.names = tuple(names)
        if not 2 <= int(order) <= 6:
            raise ValueError(f"noise test order {order!r}; allowed: 2 to 6")
        self.order = int(order)
        #: Filter coefficients of the residual, newest reading first [-].
        self.coef = np.array([(-1) ** j * math.comb(self.order, j) for j in range(self.order + 1)], float)
        s0 = np.asarray(sigma0, float)
        self.tested = s0 > 0.0
        #: Indices of the tested parameters (the others are never looked at).
        self._cols = np.flatnonzero(self.tested)
        gain = float(math.comb(2 * self.order, self.order))  # sum of the squared coefficients
        self._inv_var = 1.0 / (gain * s0[self._cols] ** 2)
        self.clip2 = float(clip) ** 2
        self.m1, m2 = clipped_moments(float(clip))
        self.v1 = (m2 - self.m1**2) * variance_factor(self.order)
        self.block_n = max(1, int(round(block / cycle)))
        self.windows_blocks = tuple(max(1, int(round(w / (self.block_n * cycle)))) for w in windows)
        self.window_s = tuple(float(w) for w in windows)
        checks_per_hour = 3600.0 / float(check_interval)
        #: Probability of a false alarm of one window test at one check [-].
        self.alpha = float(false_alarms_per_hour) / (checks_per_hour * len(self.windows_blocks))
        self.false_alarms_per_hour = float(false_alarms_per_hour)
        self._z = _z(self.alpha)
        nb = max(self.windows_blocks) + 1
        n, nt = len(self.names), self._cols.size
        self._blk_sum = np.zeros((nb, nt))   # per finished block: sum of q
        self._blk_cnt = np.zeros((nb, nt))   # per finished block: number of residuals
        self._acc = np.zeros(nt)             # the block being filled
        self._acc_n = np.zeros(nt)
        self._win_sum = [np.zeros(nt) for _ in self.windows_blocks]  # running sums over each window
        self._win_cnt = [np.zeros(nt) for _ in self.windows_blocks]
        self._pos = 0          # ring slot of the next finished block
        self._blocks = 0       # finished blocks so far
        self._in_block = 0
        self._hist = np.full((self.order, nt), np.nan)  # the last readings, newest first
        self._thr_cache: dict[int, tuple[bytes, np.ndarray]] = {}  # window -> (counts, their thresholds)
        self._coef_hist = self.coef[1:]
        #: readings of the block being filled, not yet summed (:meth:`push`), and their number
        self._pending = np.full((self.block_n, n), np.nan)
        self._n_pending = 0
        #: Reading -> the control sensor whose noise the loop turns into its real fluctuation.
        self.consequences: dict[str, str] = {}
        #: The healthy noise over the operating range (:meth:`at`; None: ``sigma0`` everywhere).
        self.process: ProcessNoiseByLoad | None = None
        self._process_key: tuple | None = None
        #: Last statistic per parameter: the largest ratio of S to its threshold over the windows [-].
        self.ratio = np.zeros(n)
        #: Estimated noise std of the last test per parameter [signal unit] (from the window of the largest ratio).
        self.sigma = np.zeros(n)

    def set_sigma0(self, sigma0) -> None:
        """Healthy 1-sigma noise per parameter from now on [signal unit] (the tested set stays as built).

        The residuals of the readings still pending (:meth:`push`: at most one block, ``block`` s)
        and of every later reading are normalised by it; the sums of finished blocks keep theirs.
        """
        s0 = np.asarray(sigma0, float)[self._cols]
        if not np.all(s0 > 0.0):
            raise ValueError("noise test: sigma0 of a tested parameter must stay > 0")
        gain = float(math.comb(2 * self.order, self.order))
        self._inv_var = 1.0 / (gain * s0**2)

    def at(self, mode: str | None, load: float) -> None:
        """Follow the operating point: the healthy noise of ``process`` (a :class:`ProcessNoiseByLoad`) at ``mode``
        (``"gas"``, ``"diesel"``) and ``load`` [% MCR]; nothing without ``process`` or a usable point."""
        p = self.process
        if p is None or mode is None or not math.isfinite(load):
            return
        key = p.key(mode, load)
        if key != self._process_key:
            self._process_key = key
            self.set_sigma0(p.sigma0(mode, load))

    def consequence_of(self, name: str, noisy) -> bool:
        """True when the excess noise of ``name`` is the process's answer to a noisy control sensor.

        ``consequences`` maps a reading to the control sensor whose noise a loop turns into real
        fluctuation of it (the governor acts on the speed pickup: the shaft power follows); while
        that sensor is in ``noisy`` (found noisy) or over its own threshold at this check, the
        reading's excess is that cause, not a second one.
        """
        cause = self.consequences.get(name)
        if cause is None:
            return False
        if cause in noisy:
            return True
        j = self.names.index(cause) if cause in self.names else -1
        return j >= 0 and bool(self.ratio[j] > 1.0)  # found noisy at this very check

    def threshold(self, n):
        """Threshold of ``S`` over ``n`` residuals [-] (scalar or array; :func:`upper_quantile`)."""
        n = np.asarray(n, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            nu = 2.0 * n * self.m1**2 / self.v1
            g = self.v1 / (2.0 * self.m1)
            a = 2.0 / (9.0 * nu)
            thr = g * nu * (1.0 - a + self._z * np.sqrt(a)) ** 3
        return float(thr) if thr.ndim == 0 else thr

    def _threshold_of_counts(self, k: int, c: np.ndarray) -> np.ndarray:
        """``threshold(max(c, 1))`` of window ``k``'s counts, kept while the counts stay the same."""
        key = c.tobytes()
        got = self._thr_cache.get(k)
        if got is None or got[0] != key:
            got = (key, self.threshold(np.maximum(c, 1.0)))
            self._thr_cache[k] = got
        return got[1]

    def push(self, v: np.ndarray) -> None:
        """Add one cycle's raw readings [signal units] (NaN: skipped; no infinities).

        The readings of a block are kept and its residuals computed in one numpy pass when the block
        is complete (:meth:`excess` reads finished blocks only): the same sums, a fraction of the cost."""
        k = self._n_pending
        self._pending[k] = v
        self._n_pending = k + 1
        if self._in_block + k + 1 >= self.block_n:
            self._flush()

    def _flush(self) -> None:
        """The residuals of the pending readings, added to the block sums row by row (as one push each)."""
        b = self._n_pending
        if not b:
            return
        self._n_pending = 0
        o = self.order
        seq = np.concatenate((self._hist[::-1], self._pending[:b, self._cols]))  # oldest first: (order + b, nt)
        # per pending row k its last `order` readings, newest first: (b, order, nt)
        hist = np.stack([seq[o - 1 - j:o - 1 - j + b] for j in range(o)], axis=1)
        d = seq[o:] + self._coef_hist @ hist
        q = np.minimum(d * d * self._inv_var, self.clip2)
        okq = q == q  # not NaN (a reading missing now or in the last `order` cycles)
        self._hist = np.ascontiguousarray(seq[-o:][::-1])
        if self._in_block == 0 and b == self.block_n:  # one whole block (always, from push): its sums
            # the block's sum row after row, in the order one push at a time adds them (accumulate is
            # sequential by definition; the block sum starts at 0, and 0 + x = x)
            self._acc += np.add.accumulate(np.where(okq, q, 0.0), axis=0)[-1]
            self._acc_n += np.count_nonzero(okq, axis=0)  # (counts: exact in floating point)
            self._in_block = b
            self._finish_block()
            return
        whole = np.count_nonzero(okq, axis=1) == okq.shape[1]
        for k in range(b):
            if whole[k]:
                self._acc += q[k]
                self._acc_n += 1.0
            else:
                self._acc += np.where(okq[k], q[k], 0.0)
                self._acc_n += okq[k]
            self._in_block += 1
            if self._in_block >= self.block_n:
                self._finish_block()

    def _finish_block(self) -> None:
        nb = self._blk_sum.shape[0]
        p = self._pos
        self._blk_sum[p] = self._acc
        self._blk_cnt[p] = self._acc_n
        self._blocks += 1
        for k, w in enumerate(self.windows_blocks):
            self._win_sum[k] += self._acc
            self._win_cnt[k] += self._acc_n
            if self._blocks > w:  # the block leaving this window
                old = (p - w) % nb
                self._win_sum[k] -= self._blk_sum[old]
                self._win_cnt[k] -= self._blk_cnt[old]
        self._pos = (p + 1) % nb
        self._acc = np.zeros_like(self._acc)
        self._acc_n = np.zeros_like(self._acc_n)
        self._in_block = 0

    def reset(self) -> None:
        """Forget the history."""
        self._blk_sum[:] = 0.0
        self._blk_cnt[:] = 0.0
        for k in range(len(self.windows_blocks)):
            self._win_sum[k][:] = 0.0
            self._win_cnt[k][:] = 0.0
        self._acc[:] = 0.0
        self._acc_n[:] = 0.0
        self._blocks = self._in_block = 0
        self._hist[:] = np.nan
        self._n_pending = 0

    def excess(self) -> np.ndarray:
        """Indices of the parameters whose noise exceeds the nominal on some full window."""
        ratio = np.zeros(self._cols.size)
        sigma = np.zeros(self._cols.size)
        for k, w in enumerate(self.windows_blocks):
            if self._blocks < w:
                continue
            s, c = self._win_sum[k], self._win_cnt[k]
            full = c >= 0.9 * w * self.block_n  # (rounding of the running sums: far from the bound)
            if not np.count_nonzero(full):
                continue
            r = np.where(full, s / self._threshold_of_counts(k, c), 0.0)
            better = r > ratio
            if np.count_nonzero(better):
                est = np.sqrt(s / np.maximum(c, 1.0) / self.m1 / self._inv_var)
                sigma = np.where(better, est, sigma)
                ratio = np.where(better, r, ratio)
        self.ratio[:] = 0.0
        self.sigma[:] = 0.0
        self.ratio[self._cols] = ratio
        self.sigma[self._cols] = sigma
        return self._cols[ratio > 1.0]


class ProcessNoiseByLoad:
    """Healthy 1-sigma noise of each reading at an operating point: class noise and process fluctuation.

    ``sigma0 = hypot(class, max(flat, envelope(mode, load)))`` [signal unit]: the transmitter's class
    noise (``[residuals.noise]``) and the healthy process's own fast fluctuation at the cycle rate,
    the larger of the flat figure (``[failure.noise.process_sigma]``, measured over healthy load
    profiles of both modes) and the load table of the mode (``[failure.noise.process_sigma_by_load]``,
    measured by ``python -m dftwin.eds.measure_process_noise``). The table is read as an upper
    envelope: at ``load`` the largest figure of the grid loads within ``load_band`` of it and of the
    two grid loads bracketing it (no dip between grid points; the band covers a load ramp, where the
    air path lags the load, and conditions between the measured ones); outside the grid the end value.

    Parameters
    ----------
    names : sequence of str
        The parameter axis.
    class_sigma : sequence of float
        Transmitter class noise per parameter [signal unit] (0: not tested).
    flat : mapping
        ``{name: sigma}`` [signal unit], every operating point.
    loads : sequence of float
        Grid loads of the tables [% MCR], increasing.
    tables : mapping
        ``{mode: {name: [sigma per grid load]}}`` [signal unit].
    load_band : float
        Half-width of the envelope band [% MCR].
    """

    def __init__(self, names, class_sigma, flat, loads=(), tables=None, load_band: float = 0.0) -> None:
        self.names = tuple(names)
        self.class_sigma = np.asarray(class_sigma, float)
        self.flat = np.array([float(flat.get(nm, 0.0)) for nm in self.names])
        self.loads = np.asarray(loads, float)
        self.load_band = float(load_band)
        self.tables = {}
        for mode, tab in (tables or {}).items():
            a = np.zeros((self.loads.size, len(self.names)))
            for j, nm in enumerate(self.names):
                if nm in tab:
                    a[:, j] = np.asarray(tab[nm], float)
            self.tables[str(mode)] = a
        self._cache: dict[tuple, np.ndarray] = {}
        # the envelope changes only where load +- band crosses a grid load or load crosses one
        self._edges = np.sort(np.concatenate((self.loads - self.load_band, self.loads, self.loads + self.load_band)))

    def key(self, mode: str, load: float) -> tuple:
        """The grid cell of ``(mode, load)`` whose envelope is the same everywhere inside (cache key)."""
        if mode not in self.tables or not self.loads.size:
            return (mode,)
        return (mode, int(np.searchsorted(self._edges, load, side="right")))

    def process(self, mode: str, load: float) -> np.ndarray:
        """Process fluctuation per parameter at ``(mode, load)`` [signal unit]."""
        tab = self.tables.get(mode)
        if tab is None or not self.loads.size:
            return self.flat.copy()
        g = self.loads
        # (half-open as the cells of key(): one envelope per cell)
        hi = int(np.searchsorted(g, load, side="right"))
        near = (g > load - self.load_band) & (g <= load + self.load_band)
        near[min(hi, g.size - 1)] = True
        near[max(hi - 1, 0)] = True
        return np.fmax(self.flat, tab[near].max(axis=0))

    def sigma0(self, mode: str, load: float) -> np.ndarray:
        """Healthy 1-sigma noise per parameter at ``(mode, load)`` [signal unit] (0 where not tested)."""
        k = self.key(mode, load)
        got = self._cache.get(k)
        if got is None:
            got = np.where(self.class_sigma > 0.0, np.hypot(self.class_sigma, self.process(mode, load)), 0.0)
            self._cache[k] = got
        return got


def _process_by_load(names, sigma0, nz, where: str) -> ProcessNoiseByLoad:
    """The ``[failure.noise]`` process figures of the configuration, checked (one-line errors naming the field)."""
    from ..errors import DataFileError

    proc = nz.get("process_sigma", {})
    bl = nz.get("process_sigma_by_load", {})
    if not isinstance(bl, dict):
        raise DataFileError(f"{where}: [failure.noise] process_sigma_by_load must be a table")
    loads = bl.get("load", [])
    try:
        loads = [float(x) for x in loads]
    except (TypeError, ValueError):
        raise DataFileError(f"{where}: [failure.noise.process_sigma_by_load] load must be a list of loads [% MCR]") from None
    if any(not (0.0 <= x <= 120.0) for x in loads) or any(b <= a for a, b in zip(loads, loads[1:])):
        raise DataFileError(f"{where}: [failure.noise.process_sigma_by_load] load must increase within 0-120 % MCR")
    band = bl.get("load_band", 0.0)
    if not isinstance(band, (int, float)) or not 0.0 <= float(band) <= 20.0:
        raise DataFileError(f"{where}: [failure.noise.process_sigma_by_load] load_band {band!r}; allowed: 0 to 20 % MCR")
    tables = {}
    for mode in ("gas", "diesel"):
        tab = bl.get(mode, {})
        for nm, vals in tab.items():
            ok = isinstance(vals, list) and len(vals) == len(loads) and all(
                isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0 for v in vals)
            if not ok:
                raise DataFileError(f"{where}: [failure.noise.process_sigma_by_load.{mode}] {nm}: {len(loads)} "
                                    "non-negative figures expected, one per load of the grid")
        tables[mode] = tab
    return ProcessNoiseByLoad(names, sigma0, proc, loads, tables, float(band))


def noise_test_from_config(names: Sequence[str], sigma0: Sequence[float], cfg) -> NoiseVarianceTest:
    """The test with the ``[failure.noise]`` settings of the EDS configuration.

    Parameters
    ----------
    names : sequence of str
        The parameter axis.
    sigma0 : sequence of float
        Nominal 1-sigma transmitter noise per parameter [signal unit] (0: not tested); the
        ``process_sigma`` of ``[failure.noise]`` (the healthy process's own fluctuation at the
        cycle rate, measured) is added in quadrature, and where ``process_sigma_by_load`` gives
        more at the operating point, that (:class:`ProcessNoiseByLoad`, :meth:`NoiseVarianceTest.at`).
    cfg : EdsConfig
        Its ``cycle`` [s] and ``raw["failure"]["noise"]``.
    """
    nz = cfg.raw.get("failure", {}).get("noise", {})
    process = _process_by_load(names, sigma0, nz, getattr(cfg, "where", "eds.toml"))
    # the healthy reading's high-frequency variance: transmitter class plus the process's own fluctuation
    base = np.where(process.class_sigma > 0.0, np.hypot(process.class_sigma, process.flat), 0.0)
    test = NoiseVarianceTest(names, base, cfg.cycle, windows=tuple(float(w) for w in nz.get("windows", (10.0, 60.0))),
                             false_alarms_per_hour=float(nz.get("false_alarms_per_hour", 1e-3)),
                             check_interval=float(nz.get("check_interval", 1.0)), clip=float(nz.get("clip", 4.0)),
                             order=int(nz.get("order", 4)))
    test.consequences = {str(k): str(v) for k, v in nz.get("consequences", {}).items()}
    if process.tables and process.loads.size:
        test.process = process
    return test
