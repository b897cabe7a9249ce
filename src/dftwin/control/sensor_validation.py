"""Validation of a control sensor's reading against plausibility and an expected value.

The ECS checks each reading it controls on (engine speed, charge air
pressure) before it uses it, independently of the EDS, as a real engine
control system does. The checks, in this order, each naming the failure
``kind`` it reports:

``non_finite``
    the reading is NaN or infinite;
``wire_break``
    below the transmitter range (a broken 4-20 mA loop reads < 4 mA), or
    exactly at the range low end while the expected value is well above it;
``out_of_range``
    above the transmitter range;
``rate``
    ``rate_count`` step changes faster than ``max_rate`` within
    ``rate_window`` (no physical engine quantity moves that fast);
``frozen``
    the reading has not changed for ``frozen_window`` although the sensor is
    known to carry noise (its mean step change over the ``frozen_window`` before
    it stopped was above ``frozen_noise_floor``: a settling noise-free reading
    reaches its constant through steps below it), or although the expected value moved more than
    ``frozen_move`` (per unit of scale) since the reading stopped changing; or, averaged over 1 s, it did not follow
    the expected value (``follow_*``, optional: the expected value moved by
    ``follow_min`` over ``follow_lag`` while the reading moved less than
    ``follow_ratio`` of that: a frozen value with noise on top);
``frozen`` (shaft follow, optional, the speed: ``shaft_follow_*``)
    the independent pickups' vote departed more than ``shaft_follow_departure`` (per unit) within
    ``shaft_follow_window`` while the reading, averaged over 1 s, moved less than
    ``shaft_follow_ratio`` of that: a reading stuck with noise on top, which lets the governor run
    the shaft away (no reading jump in between: the start of a gain or offset fault is a jump, after
    which the reading follows the shaft again; a drift moves the shaft below the departure rate);
``discrepancy``
    further than ``discrepancy`` (per unit of the expected value's scale)
    from the expected value for ``discrepancy_time``: beyond what a sensor
    correction may fix.

A failure latches (a failed transmitter stays failed until the operator
resets it after repair). Thresholds: ``data/protection.toml``.
"""

from __future__ import annotations

import math
from collections import deque

from dftwin.control.window_means import PairedMeans


class ControlSensorCheck:
    """Plausibility checks of one control sensor, one call per control step.

    Parameters
    ----------
    signal : str
        Sensor name (for messages).
    config : dict
        The ``[speed_validation]`` or ``[boost_validation]`` table.
    span : tuple of float
        Transmitter range ``(low, high)`` [signal unit].
    dt : float
        Control step [s].

    Attributes
    ----------
    failed : str or None
        The failure kind once declared (latched), else None.
    deviation : float
        Per-unit deviation from the expected value when the failure was
        declared (NaN when unknown).
    """

    def __init__(self, signal: str, config: dict, span: tuple[float, float], dt: float) -> None:
        self.signal = signal
        c = config
        self.dt = float(dt)
        self.lo, self.hi = float(span[0]), float(span[1])
        self.max_step = float(c["max_rate"]) * self.dt
        self.rate_count = int(c["rate_count"])
        self.rate_window = float(c["rate_window"])
        self.frozen_n = max(2, int(round(float(c["frozen_window"]) / self.dt)))
        self.noise_floor = float(c["frozen_noise_floor"])
        self.frozen_move = float(c["frozen_move"])
        #: the follow check is optional (not for a reading its own loop holds at a setpoint)
        self.follow = "follow_min" in c
        self.follow_min = float(c.get("follow_min", math.inf))
        self.follow_ratio = float(c.get("follow_ratio", 0.0))
        self.follow_lag = float(c.get("follow_lag", math.inf))
        self.follow_settle = float(c.get("follow_settle", 10.0))
        self.follow_settle_band = float(c.get("follow_settle_band", 0.02))
        self.discrepancy = float(c["discrepancy"])
        self.discrepancy_time = float(c["discrepancy_time"])
        #: the shaft-follow check (speed only): the reading must move with the independent pickups
        self.shaft_follow = "shaft_follow_window" in c
        self.shaft_window = float(c.get("shaft_follow_window", math.inf))
        self.shaft_departure = float(c.get("shaft_follow_departure", math.inf))
        self.shaft_ratio = float(c.get("shaft_follow_ratio", 0.0))
        self.shaft_reset = float(c.get("shaft_follow_reset_step", 0.0))
        self.shaft_confirm = int(c.get("shaft_follow_confirm", 2))
        self._sh_means = PairedMeans()
        self._sh_hits = 0
        self.failed: str | None = None
        self.deviation = math.nan
        self.detail = ""
        self._prev = math.nan
        self._rate_times: deque[float] = deque()
        self._same = 0
        self._exp0 = math.nan
        #: |step| of the last ``frozen_n`` steps (zeros included) before the reading stopped changing:
        #: a noisy sensor that freezes stops from noise-sized steps, a noise-free reading that settles
        #: (a simulated sensor after a transient) reaches its constant through ever smaller steps.
        self._recent_steps: deque[float] = deque(maxlen=self.frozen_n)
        self._step_mean = 0.0
        self._disc_since: float | None = None
        # 1 s means of (reading, expected) for the follow check
        self._means = PairedMeans()
        self._follow_hits = 0

    def restart_follow(self) -> None:
        """Start the follow check's span again (an intervention changed how the reading relates to its expected value).

        The EDS's EWG test drives the waste gate to its reference opening so that a biased boost reading
        shows its bias: the reading then moves by the bias against its expected value, by design. Judged
        across it together with a load ramp, a +7.7 % boost offset "moved -1.2 % while the expected value
        moved -10.2 % in 40 s" and was failed as frozen (campaign seed 13, C13-0367)."""
        self._means.clear()
        self._follow_hits = 0

    def _fail(self, kind: str, deviation: float, detail: str) -> str:
        self.failed = kind
        self.deviation = deviation
        self.detail = detail
        return kind

    def update(self, t: float, x: float, expected: float, scale: float, expected_ok: bool) -> str | None:
        """Check the reading ``x`` at time ``t``.

        Parameters
        ----------
        t : float
            Engine time [s].
        x : float
            The reading [signal unit].
        expected : float
            What the reading should be (independent pickups, DD reference,
            table estimate) [signal unit].
        scale : float
            Scale of the per-unit deviation (rated speed, or the expected
            boost) [signal unit].
        expected_ok : bool
            Whether ``expected`` is trustworthy (the comparisons are skipped
            otherwise).

        Returns
        -------
        str or None
            The failure kind when the reading is declared failed at this step.
        """
        if self.failed is not None:
            return None
        dev = (x - expected) / scale if (expected_ok and math.isfinite(x) and scale > 0) else math.nan
        if not math.isfinite(x):
            return self._fail("non_finite", math.nan, "reading is not a number")
        if x < self.lo:
            return self._fail("wire_break", dev, f"reading {x:.4g} below the transmitter range {self.lo:g}-{self.hi:g}")
        if x > self.hi:
            return self._fail("out_of_range", dev, f"reading {x:.4g} above the transmitter range {self.lo:g}-{self.hi:g}")
        if x == self.lo and expected_ok and expected > self.lo + 0.1 * (self.hi - self.lo):
            return self._fail("wire_break", dev, f"reading at the range end {self.lo:g} while {expected:.4g} is expected")
        prev = self._prev
        self._prev = x
        if math.isfinite(prev):
            step = abs(x - prev)
            # rate
            if step > self.max_step:
                self._rate_times.append(t)
                while self._rate_times and self._rate_times[0] < t - self.rate_window:
                    self._rate_times.popleft()
                if len(self._rate_times) >= self.rate_count:
                    return self._fail("rate", dev, f"{len(self._rate_times)} jumps faster than "
                                      f"{self.max_step / self.dt:g} per s within {self.rate_window:g} s")
            # frozen
            if step == 0.0:
                if self._same == 0:
                    self._exp0 = expected
                    rec = self._recent_steps
                    self._step_mean = sum(rec) / len(rec) if len(rec) == rec.maxlen else 0.0
                self._same += 1
                self._recent_steps.append(0.0)
            else:
                self._same = 0
                if step <= self.max_step:  # a jump (a fault starting) is not the sensor's noise
                    self._recent_steps.append(step)
            if self._same >= self.frozen_n:
                if self._step_mean > self.noise_floor:
                    return self._fail("frozen", dev, f"reading constant for {self._same * self.dt:.2f} s although "
                                      "the sensor carries noise (noise gone)")
                moved = (expected - self._exp0) / scale if (expected_ok and scale > 0) else math.nan
                if math.isfinite(moved) and abs(moved) > self.frozen_move:
                    return self._fail("frozen", dev, f"reading constant for {self._same * self.dt:.2f} s while the "
                                      f"expected value moved {100 * moved:+.1f} %")
        if expected_ok and math.isfinite(dev):
            kind = self._follow(t, x, expected, scale) if self.follow else None
            if kind:
                return kind
            kind = self._shaft_follow(t, x, prev, expected, scale) if self.shaft_follow else None
            if kind:
                return kind
            if abs(dev) > self.discrepancy:
                if self._disc_since is None:
                    self._disc_since = t
                if t - self._disc_since >= self.discrepancy_time - 1e-9:
                    return self._fail("discrepancy", dev, f"reading {100 * dev:+.1f} % from the expected value "
                                      f"(limit {100 * self.discrepancy:g} %) for {self.discrepancy_time:g} s")
            else:
                self._disc_since = None
        else:
            self._disc_since = None
            self._shaft_clear()
        return None

    def _shaft_clear(self) -> None:
        self._sh_means.clear()
        self._sh_hits = 0

    def _shaft_follow(self, t: float, x: float, prev: float, expected: float, scale: float) -> str | None:
        """The reading against the independent pickups' vote ``expected``: 1 s means over ``shaft_follow_window``."""
        if math.isfinite(prev) and abs(x - prev) > self.shaft_reset * scale:
            # a step of the reading (a gain or offset fault starting, a spike, a noisy sensor): start over
            self._shaft_clear()
            return None
        pm = self._sh_means
        if not pm.add(t, x, expected):
            return None
        pm.keep_one_before(t - self.shaft_window + 1e-9)
        t0, x0, e0 = pm.means[0]
        _, mx, me = pm.means[-1]
        if t - t0 < self.shaft_window - 1e-9:
            return None
        de, dx = (me - e0) / scale, (mx - x0) / scale
        if abs(de) > self.shaft_departure and abs(dx) < self.shaft_ratio * abs(de):
            self._sh_hits += 1
            if self._sh_hits >= self.shaft_confirm:
                return self._fail("frozen", (x - expected) / scale,
                                  f"reading moved {100 * dx:+.2f} % while the independent pickups moved {100 * de:+.2f} % "
                                  f"in {t - t0:.0f} s: it does not follow the shaft")
        else:
            self._sh_hits = 0
        return None

    def _follow(self, t: float, x: float, expected: float, scale: float) -> str | None:
        pm = self._means
        if not pm.add(t, x, expected):
            return None
        pm.drop_before(t - self.follow_lag - 0.5)
        t0, x0, e0 = pm.means[0]
        _, mean_x, mean_e = pm.means[-1]
        if t - t0 < self.follow_lag - 1.5:
            return None
        # judge only once the expected value has settled (the true value lags it by the plant's time constants)
        recent = [e for (tt, _, e) in pm.means if tt >= t - self.follow_settle - 0.5]
        settled = (max(recent) - min(recent)) / scale < self.follow_settle_band if recent else False
        de, dx = (mean_e - e0) / scale, (mean_x - x0) / scale
        # a frozen reading moves neither from end to end nor in between: a healthy one that went down and
        # back up with the engine inside the window (two load ramps within follow_lag) is live (campaign
        # seed 4242 C4242-0054, diesel 40 -> 26.5 -> 35 %: the boost reading ranged 15 %, moved +3 % net)
        span = (max(m[1] for m in pm.means) - min(m[1] for m in pm.means)) / scale
        if settled and abs(de) > self.follow_min and abs(dx) < self.follow_ratio * abs(de) \
                and span < self.follow_ratio * abs(de):
            self._follow_hits += 1
            if self._follow_hits >= 2:
                return self._fail("frozen", (x - expected) / scale,
                                  f"reading moved {100 * dx:+.1f} % while the expected value moved {100 * de:+.1f} % "
                                  f"in {t - t0:.0f} s: it does not follow the engine")
        else:
            self._follow_hits = 0
        return None
