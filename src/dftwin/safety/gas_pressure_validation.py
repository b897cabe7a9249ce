"""Validation of the gas manifold pressure transmitter against the GVU control valve.

The GVU's PI loop holds the gas manifold pressure *reading* at its setpoint, so
the setpoint says nothing about the reading. The GVU control valve does: its
flow law (the plant's Stodola ellipse law, Watson & Janota 1982 sec. 4.4)

    m = C x / 100 * p_s / sqrt(T) * sqrt(1 - (p_m / p_s)^2)

joins the valve position ``x`` [%] (position feedback), the GVU inlet
pressure ``p_s`` [bar], the gas temperature ``T`` [K] and the GVU flow meter
reading ``m`` [kg/s] to the manifold pressure ``p_m``; solved for ``p_m``
(:func:`manifold_pressure_from_gvu_valve`) it is an analytical redundancy of
the transmitter, independent of its reading. A leak downstream of the valve
or a GAV that does not follow changes the flow, not the law.

:class:`GasManifoldPressureValidation` runs, every control step in gas mode,
the checks of :class:`dftwin.control.sensor_validation.ControlSensorCheck`
(non finite, wire break, out of range, rate, frozen: noise gone, or constant
while the valve estimate moved) with the valve estimate (first-order filtered
against the meter noise) as expected value, and a *follow* check: over
``follow_window`` the 1 s means of the valve estimate moved by more than
``follow_min`` (per unit) while the reading's means moved less than
``follow_ratio`` of that: the reading does not respond to the valve (a frozen
value with noise on top; the GVU integrator winds the valve away and the true
pressure with it). A reading that *moved* within the window is live, whatever
its means did: a gain or offset starting steps the reading away from the
setpoint and the fast PI loop (Ti 0.57 s) pulls it back within a second, so
its 1 s means end where they began while the valve estimate has moved by the
bias. The follow check therefore calls a reading frozen only when the range of
its ``follow_sub_mean`` means over the window is also below ``follow_ratio``
of the estimate's move and below ``follow_live_sigma`` times their own noise
(the reading's sample-to-sample noise, estimated from the median step between
consecutive samples, robust to the one step a bias makes, divided by the square
root of the samples per sub-mean). After a window in which the reading moved
(so, or by more than ``follow_min`` between its 1 s means), the follow check
waits the estimate's settling time (3 ``estimate_time_constant``) before it
judges again: the filtered estimate is still converging on the new true
pressure, while the loop has long brought the reading to its setpoint.

Below ``min_valve_position`` the law of a nearly shut valve says little; there the *shut* check holds instead: the valve stayed
shut for ``shut_time`` while the reading fell by less than ``shut_drop`` (per
unit): the GAVs keep drawing gas from the manifold (0.6 m3: some 0.2 bar/s at
25 % load), so a live reading falls and the PI loop opens the valve again
within a fraction of a second; a reading frozen (or biased) above the
setpoint shuts the valve for good and starves the engine. A gain or offset within what a correction factor may fix
moves with the valve and is left to the EDS; a static discrepancy beyond
``discrepancy`` (the largest deviation a correction factor may fix,
``eds.toml [correction] max_deviation``) is a failure: after
``discrepancy_time`` (the filtered estimate lags a fast true change), or at
once when a single step of the reading, faster than the gas can move
(``max_rate``), opened that discrepancy: the manifold pressure cannot jump,
so the transmitter did (a gross gain or offset that would shut or open the
valve wide within seconds).

Thresholds: ``data/ess.toml [gas_pressure_validation]``. A failure latches;
the ESS then requests a gas trip (``[sensor_failure]``): without a valid
manifold pressure the GVU cannot control the gas pressure.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

from dftwin.control.sensor_validation import ControlSensorCheck
from dftwin.control.window_means import PairedMeans

__all__ = ["manifold_pressure_from_gvu_valve", "GasManifoldPressureValidation"]


def manifold_pressure_from_gvu_valve(position: float, supply_pressure: float, flow: float, coefficient: float,
                                     gas_temperature: float) -> float:
    """Gas manifold pressure the GVU valve's ellipse law gives for a metered flow.

    Parameters
    ----------
    position : float
        GVU control valve position [% open].
    supply_pressure : float
        Gas pressure before the GVU valve [bar abs].
    flow : float
        Gas flow through the GVU valve (flow meter) [kg/s].
    coefficient : float
        Ellipse-law coefficient of the fully open valve [kg K^0.5 / (s bar)].
    gas_temperature : float
        Gas temperature at the valve [K].

    Returns
    -------
    float
        Downstream (manifold) pressure [bar abs]; NaN when the flow is not
        possible through that opening (or an input is not finite / positive).

    Examples
    --------
    >>> round(manifold_pressure_from_gvu_valve(50.0, 6.0, 0.4, 2.8, 300.0), 3)
    3.393
    """
    if not all(math.isfinite(v) for v in (position, supply_pressure, flow, coefficient, gas_temperature)):
        return math.nan
    cap = coefficient * position / 100.0 * supply_pressure / math.sqrt(gas_temperature)  # kg/s at p_m = 0
    if cap <= 0.0 or flow < 0.0:
        return math.nan
    z = flow / cap
    if z >= 1.0:
        return math.nan
    return supply_pressure * math.sqrt(1.0 - z * z)


class GasManifoldPressureValidation:
    """Plausibility of the gas manifold pressure reading, one call per control step (gas mode).

    Parameters
    ----------
    config : Mapping
        ``data/ess.toml [gas_pressure_validation]`` (numbers as in
        :class:`~dftwin.control.sensor_validation.ControlSensorCheck`, plus
        ``estimate_time_constant``, ``min_valve_position``, ``follow_window``,
        ``follow_min``, ``follow_ratio``, ``follow_confirm``).
    span : tuple of float
        Transmitter range (low, high) [bar].
    dt : float
        Control step [s].

    Attributes
    ----------
    failed : str or None
        Failure kind once declared (latched).
    detail : str
        Why.
    estimate : float
        Filtered valve estimate of the manifold pressure [bar] (NaN before one).
    """

    def __init__(self, config: Mapping, span: tuple[float, float], dt: float) -> None:
        c = dict(config)
        self.check = ControlSensorCheck("gas_manifold_pressure", c, span, dt)
        self.dt = float(dt)
        self.tau = float(c["estimate_time_constant"])
        self.min_position = float(c["min_valve_position"])
        self.follow_window = float(c["follow_window"])
        self.follow_min = float(c["follow_min"])
        self.follow_ratio = float(c["follow_ratio"])
        self.follow_confirm = int(c["follow_confirm"])
        self.follow_live_sigma = float(c.get("follow_live_sigma", 6.0))
        self._range = _ReadingRange(max(1, round(float(c.get("follow_sub_mean", 0.1)) / self.dt)),
                                    self.follow_window + 1.5)
        self._live_until = -math.inf
        self._x_last = math.nan
        self.shut_time = float(c["shut_time"])
        self.shut_drop = float(c["shut_drop"])
        self._shut_since: float | None = None
        self._shut_p0 = math.nan
        self.estimate = math.nan
        #: no comparison with the estimate before its filter has settled (3 time constants: 5 % of its start error)
        self.settle = 3.0 * self.tau
        self._t_est0: float | None = None
        self.failed: str | None = None
        self.detail = ""
        self.deviation = math.nan
        self._means = PairedMeans()
        self._hits = 0

    def reset_estimate(self) -> None:
        """Forget the valve estimate and its means (after a mode change: the manifold was vented)."""
        self.estimate = math.nan
        self._t_est0 = None
        self._means.clear()
        self._range.clear()
        self._hits = 0

    def update(self, t: float, reading: float, raw_estimate: float, position: float,
               expected_fall: float = math.inf) -> str | None:
        """Judge one step.

        Parameters
        ----------
        t : float
            Engine time [s].
        reading : float
            Gas manifold pressure reading [bar].
        raw_estimate : float
            :func:`manifold_pressure_from_gvu_valve` of this step [bar] (NaN: none).
        position : float
            GVU valve position [% open] (the estimate is used above ``min_valve_position``).
        expected_fall : float, optional
            How far a live reading falls over ``shut_time`` with the valve shut [bar]:
            the gas the GAVs admit over that time divided by the manifold's storage
            [kg/bar]; the shut check judges only when this is at least twice
            ``shut_drop`` of the reading (the GAVs draw gas). Default: always judged.

        Returns
        -------
        str or None
            The failure kind when declared at this step.
        """
        if self.failed is not None:
            return None
        usable = math.isfinite(raw_estimate) and math.isfinite(position) and position >= self.min_position
        kind = self._shut(t, reading, position, expected_fall)
        if kind:
            return kind
        if usable:
            if not math.isfinite(self.estimate):
                self.estimate, self._t_est0 = raw_estimate, t
            else:
                self.estimate += min(self.dt / self.tau, 1.0) * (raw_estimate - self.estimate)
        elif not math.isfinite(raw_estimate):
            self.estimate, self._t_est0 = math.nan, None
        est = self.estimate
        settled = self._t_est0 is not None and t - self._t_est0 >= self.settle - 1e-9
        ok = usable and settled and math.isfinite(est) and est > 0.0
        kind = self.check.update(t, reading, est if ok else math.nan, est if ok else 1.0, ok)
        if kind:
            return self._fail(kind, self.check.deviation, self.check.detail)
        prev, self._x_last = self._x_last, reading
        if ok and math.isfinite(reading) and math.isfinite(prev) and abs(reading - prev) > self.check.max_step:
            before, after = (prev - est) / est, (reading - est) / est
            if abs(after) > self.check.discrepancy and abs(before) <= self.check.discrepancy:
                return self._fail("discrepancy", after,
                                  f"reading jumped {reading - prev:+.3f} bar in one step (the gas moves at most "
                                  f"{self.check.max_step:.2f} bar) to {100 * after:+.1f} % from the GVU valve estimate "
                                  f"(limit {100 * self.check.discrepancy:g} %)")
        if ok and math.isfinite(reading):
            return self._follow(t, reading, est)
        return None

    def _shut(self, t: float, x: float, position: float, expected_fall: float) -> str | None:
        """The valve shut for ``shut_time`` while the reading did not fall by ``shut_drop``."""
        draws = not (expected_fall < 2.0 * self.shut_drop * x)  # NaN: unknown, judged
        if not (draws and math.isfinite(position) and position < self.min_position and math.isfinite(x) and x > 0.0):
            self._shut_since = None
            return None
        if self._shut_since is None:
            self._shut_since, self._shut_p0 = t, x
            return None
        drop = (self._shut_p0 - x) / self._shut_p0
        if drop >= self.shut_drop:
            self._shut_since = None  # a live reading: the manifold empties
            return None
        if t - self._shut_since >= self.shut_time - 1e-9:
            return self._fail("frozen", math.nan,
                              f"GVU valve shut (< {self.min_position:g} %) for {t - self._shut_since:.1f} s while the "
                              f"reading fell by only {100 * drop:+.1f} % (a live reading falls as the GAVs draw the "
                              "manifold empty): it does not respond to the valve")
        return None

    def _fail(self, kind: str, deviation: float, detail: str) -> str:
        self.failed, self.deviation, self.detail = kind, deviation, detail
        return kind

    def _moved(self, t0: float, e: float, de: float) -> bool:
        """The reading's sub-means since ``t0`` spanned more than a frozen reading's could.

        Parameters
        ----------
        t0 : float
            Start of the follow window [s].
        e : float
            Valve estimate [bar] (the per-unit scale).
        de : float
            The estimate's move over the window [per unit].

        Returns
        -------
        bool
            True when the range of the sub-means exceeds both ``follow_ratio`` x
            ``|de|`` and ``follow_live_sigma`` sub-mean noise standard deviations.
        """
        span, sigma = self._range.since(t0)
        if not math.isfinite(span):
            return False
        return span / e > self.follow_ratio * abs(de) and span > self.follow_live_sigma * sigma

    def _follow(self, t: float, x: float, e: float) -> str | None:
        self._range.add(t, x)
        pm = self._means
        if not pm.add(t, x, e):
            return None
        pm.drop_before(t - self.follow_window - 0.5)
        t0, x0, e0 = pm.means[0]
        _, mx, me = pm.means[-1]
        if t - t0 < self.follow_window - 0.5:
            return None
        de, dx = (me - e0) / me, (mx - x0) / me
        if abs(dx) > self.follow_min:
            # the reading itself moved: the filtered estimate chases that move for its settling time
            self._live_until, self._hits = t + self.settle, 0
            return None
        if t < self._live_until:
            return None
        if abs(de) > self.follow_min and abs(dx) < self.follow_ratio * abs(de):
            if self._moved(t0, me, de):
                self._live_until, self._hits = t + self.settle, 0
                return None
            self._hits += 1
            if self._hits >= self.follow_confirm:
                return self._fail("frozen", (x - e) / e,
                                  f"reading moved {100 * dx:+.1f} % while the GVU valve estimate of the manifold "
                                  f"pressure moved {100 * de:+.1f} % in {t - t0:.0f} s: it does not respond to the valve")
        else:
            self._hits = 0
        return None


class _ReadingRange:
    """Short means of a reading and its sample-to-sample steps, for the live-range test.

    Parameters
    ----------
    sub_n : int
        Samples per sub-mean.
    keep : float
        How long sub-means and steps are kept [s].
    """

    def __init__(self, sub_n: int, keep: float) -> None:
        self.sub_n = sub_n
        self.keep = keep
        self.clear()

    def clear(self) -> None:
        """Forget everything."""
        self._sum, self._n = 0.0, 0
        self._subs: deque[tuple[float, float]] = deque()
        self._steps: deque[tuple[float, float]] = deque()
        self._prev = math.nan

    def add(self, t: float, x: float) -> None:
        """One sample ``x`` [bar] at ``t`` [s]."""
        if math.isfinite(self._prev):
            self._steps.append((t, abs(x - self._prev)))
            while self._steps[0][0] < t - self.keep:
                self._steps.popleft()
        self._prev = x
        self._sum += x
        self._n += 1
        if self._n >= self.sub_n:
            self._subs.append((t, self._sum / self._n))
            self._sum, self._n = 0.0, 0
            while self._subs and self._subs[0][0] < t - self.keep:
                self._subs.popleft()

    def since(self, t0: float) -> tuple[float, float]:
        """Range of the sub-means since ``t0`` and their noise standard deviation [bar] (NaN, NaN: too few).

        The noise is the samples' (median |step| of Gaussian samples is 0.6745 sqrt(2) sigma, robust to the
        one step a bias makes) over the square root of the samples per sub-mean.
        """
        xs = [m for (tt, m) in self._subs if tt >= t0 - 1e-9]
        steps = sorted(d for (tt, d) in self._steps if tt >= t0 - 1e-9)
        if len(xs) < 3 or len(steps) < 3:
            return math.nan, math.nan
        sigma = steps[len(steps) // 2] / (0.6745 * math.sqrt(2.0)) / math.sqrt(self.sub_n)
        return max(xs) - min(xs), sigma
