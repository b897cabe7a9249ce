"""What the EDS does with a drifting sensor (docs/eds.md "Drifts").

A mixin of :class:`dftwin.eds.diagnostics.EngineDiagnostics`; the bookkeeping of the error
estimates is :class:`dftwin.eds.drift_watch.DriftWatch`.

1. **Recognised.** A corrected sensor found off again, conclusively (the rules of any CF), the
   same way, by more than an earlier estimate at the same steady level (:meth:`DriftWatch.grows`):
   one ``sensor_abnormality`` detection of kind ``drift`` with the rate [%/s] of the line through
   every estimate since the first factor and the advice to recalibrate or replace.
2. **Followed.** The factor is updated at every conclusive judgement (no fixed number of
   updates) and, between them, follows the fitted line ``CF(t) = 1 / (1 + e(t))`` no further
   ahead than the evidence spans; beyond that it is held (event ``drift_held``). An estimate that
   falls short of the line by ``drift_z`` sigma ends the tracking (event ``drift_stopped``): a
   constant factor again.
3. **Failed.** When the accumulated raw error passes the sensor's limit (see
   :meth:`DriftCorrection._drift_limit`) the sensor is declared failed: its factor removed, the
   sensor excluded from the diagnosis, ``sensor_failure`` of kind ``drift``. A control sensor then
   runs on its substitute (the loop reads :attr:`drift_failures`), never on a factor.
"""

from __future__ import annotations

import math

from .drift_watch import DriftWatch

_EPS = 1e-9


def _pct(x: float) -> str:
    return f"{x * 100.0:+.2f} %"


class DriftCorrection:
    """Drift recognition, tracking and failure of corrected sensors (mixed into the EDS)."""

    def _drift_init(self) -> None:
        co = self.config.raw.get("correction", {})
        #: Significance of a growth / a shortfall against the fitted line [sigma] (eds.toml drift_z).
        self.drift_z = float(co.get("drift_z", 3.0))
        self._drift = DriftWatch(self.drift_z, self.config.load_tolerance)
        #: Sensors declared failed for their drift, in order: ``dict(time, signal, error, rate, limit)``;
        #: the loop hands a control sensor to its substitute.
        self.drift_failures: list[dict] = []
        self._drift_told: set[tuple[str, str]] = set()
        self._drift_skip_next = False

    # ------------------------------------------------------------------ the limit
    def _drift_limit(self, sensor: str) -> float:
        """Accumulated raw error [-] beyond which a drifting sensor is failed.

        The sensor's own warning-zone limit (eds.toml ``[zones] warning`` or its override: the
        paper's Fig. 4 boundary between the EDS warning and alarm zones, 5 %). The paper corrects
        *uncalibrated* sensors (drift, offset, gain) and maintains *defective* ones; a reading
        whose own error, still growing, has carried it into the alarm zone is defective: its
        factor would rest on an extrapolation of a fault that does not hold still, over a size
        the paper calls an alarm. A constant bias keeps its (verified) factor up to
        ``max_deviation``; a drift does not."""
        i = self.index.get(sensor)
        return float(self._warning[i]) if i is not None else 0.05

    def _drift_settled(self, t: float) -> bool:
        """True when the engine has settled since its last demand change (eds.toml settle_after_load_change)."""
        from ..signals import MODE_NAMES

        mode_name = MODE_NAMES.get(self._mode or 1, "diesel")
        since = t - self._steady.demand_since
        return (since >= self.hcfg.settle_after_load_change.get(mode_name, 0.0) - _EPS
                or self._steady.demand_since == self._first_demand)

    # ------------------------------------------------------------------ at a conclusive update
    def _drift_before_update(self, t: float, sensor: str, cf: float, sigma_cf: float, events) -> bool:
        """Called by ``_apply`` before a factor ``cf`` is composed onto ``sensor``'s: False when the
        sensor is declared failed instead (its accumulated drift past the limit)."""
        self._drift_pending = None
        prev = self.correction_factors.get(sensor)
        if prev is None:
            return True
        total = prev * cf
        e_new = 1.0 / total - 1.0
        sig = sigma_cf / (cf * cf * prev) if math.isfinite(sigma_cf) and cf > 0 else math.nan
        if not math.isfinite(sig) or sig <= 0.0:
            sig = self.hcfg.cf_max_sigma
        tr = self._drift.track(sensor)
        mode, load = int(self._mode or 1), float(self._steady.load)
        if tr is not None and tr.state == "tracking" and self._drift.short_of_line(sensor, t, e_new, sig):
            self._drift_pending = ("stopped", e_new, sig)
            return True
        grown = None
        if tr is not None and (tr.recognised is None or tr.state == "stopped") and self._drift_settled(t):
            grown = self._drift.grows(sensor, t, e_new, sig, mode, load)
        drifting = (tr is not None and tr.recognised is not None) or grown is not None
        if drifting and abs(e_new) >= self._drift_limit(sensor):
            self._drift.observe(sensor, t, e_new, sig, mode, load)
            if tr.recognised is None:
                self._drift.recognise(sensor, t)
            self._drift_failed(t, sensor, e_new, events)
            return False
        if grown is not None:
            self._drift_pending = ("grown", e_new, sig, grown)
        return True

    def _drift_after_update(self, t: float, sensor: str, rec: dict, events) -> str:
        """Called by ``_apply`` once the factor is in force: record the estimate; returns a note."""
        total = rec["total"]
        pend = getattr(self, "_drift_pending", None)
        self._drift_pending = None
        e = 1.0 / total - 1.0
        sig = pend[2] if pend else self.hcfg.cf_max_sigma
        if pend is None:
            sf = rec.get("factor_sigma", math.nan)
            if math.isfinite(sf) and rec["factor"] > 0:
                sig = max(sf / (rec["factor"] ** 2 * (total / rec["factor"])), 1e-6)
        tr = self._drift.observe(sensor, t, e, sig, int(self._mode or 1), float(self._steady.load))
        if pend is not None and pend[0] == "grown":
            first = tr.recognised is None
            self._drift.recognise(sensor, t)
            if first:
                self._announce_drift(t, sensor, e, sig, pend[3], events)
            else:  # a drift that had stopped resumes: the line is followed again (one alarm per cause)
                self._emit(events, t, "UDS", "drift_resumed", sensor, "warning",
                           f"{self._label(sensor)}: drifting again ({_pct(pend[3].error)} -> {_pct(e)} at the same level): "
                           "the factor follows the drift line again", message=True, error=e)
        elif pend is not None and pend[0] == "stopped":
            self._drift.stop(sensor)
            self._emit(events, t, "UDS", "drift_stopped", sensor, "warning",
                       f"{self._label(sensor)}: its error {_pct(e)} fell short of the fitted drift line by more than "
                       f"{self.drift_z:g} sigma: the drift stopped (or slowed); the factor is held constant again; "
                       f"{self.knowledge.maintenance(sensor)}", message=True, error=e)
            return " (the drift stopped: constant factor)"
        if tr.recognised is not None and tr.state in ("tracking", "held"):
            tr.state = "tracking"
            rec["drift_update"] = tr.updates
            f = tr.fit()
            if f is not None:
                rec["drift_rate"] = f.rate
            if tr.updates == 0:
                return " (drift recognised: the factor follows the drift line from here)"
            return f" (drift update {tr.updates}: the drift line refitted)"
        return ""

    # ------------------------------------------------------------------ announcements
    def _announce_drift(self, t: float, sensor: str, e_now: float, sigma: float, earlier, events) -> None:
        """One detection of kind ``drift`` (one per cause, ISA-18.2)."""
        tr = self._drift.track(sensor)
        f = tr.fit()
        rate = f.rate if f is not None else math.nan
        rs = f.rate_sigma if f is not None else math.nan
        t0 = tr.observations[0].time
        eff = next((x for x in self.knowledge.for_mode(self._mode or 1) if x.sensor == sensor), None)
        key = eff.key if eff is not None and eff.key in self.index else sensor
        dev = float(self._rd[self.index[key]]) if key in self.index else e_now
        limit = self._drift_limit(sensor)
        self.detections.append({"time": t, "signal": sensor, "classification": "sensor_abnormality", "kind": "drift",
                                "deviation": dev if math.isfinite(dev) else e_now, "key_parameter": key,
                                "estimated_error": e_now, "estimated_error_sigma": sigma, "drift_rate": rate,
                                "drift_rate_sigma": rs, "drift_rate_pct_per_s": 100.0 * rate, "since": t0,
                                "failure_limit": limit})
        self._emit(events, t, "EDS", "detection", sensor, "alarm",
                   f"{self._label(sensor)} drifting: its raw reading error grew from {_pct(earlier.error)} "
                   f"({earlier.time:.0f} s) to {_pct(e_now)} ({t:.0f} s) at the same load and mode; fitted rate "
                   f"{rate * 100.0:+.4f} %/s +- {rs * 100.0:.4f} %/s since {t0:.0f} s: a sensor fault that does not hold "
                   f"still; the correction factor now follows the drift while the EDS confirms it; declared failed at "
                   f"{limit * 100.0:.0f} % accumulated error; recalibrate or replace: {self.knowledge.maintenance(sensor)}",
                   message=True, classification="sensor_abnormality", deviation=dev, failure="drift",
                   drift_rate=rate, drift_rate_pct_per_s=100.0 * rate)

    def _drift_failed(self, t: float, sensor: str, error: float, events) -> None:
        """The accumulated drift passed its limit: failed, no factor, excluded; the loop substitutes."""
        tr = self._drift.track(sensor)
        f = tr.fit() if tr is not None else None
        rate = f.rate if f is not None else math.nan
        limit = self._drift_limit(sensor)
        self._drift.fail(sensor, t)
        self._drop_cf(t, sensor, f"drift past {limit * 100.0:.0f} %")
        self._status_failed.add(sensor)
        self._drift_skip_next = True  # the reading steps by the factor removed: not a rate failure of its own
        self.drift_failures.append({"time": t, "signal": sensor, "error": error, "rate": rate, "limit": limit})
        self.detections.append({"time": t, "signal": sensor, "classification": "sensor_failure", "kind": "drift",
                                "deviation": error, "accumulated_error": error, "drift_rate": rate,
                                "drift_rate_pct_per_s": 100.0 * rate, "failure_limit": limit, "value": math.nan})
        self._emit(events, t, "EDS", "sensor_failure", sensor, "alarm",
                   f"{self._label(sensor)}: sensor failure, drift: its accumulated error {_pct(error)} "
                   f"(rate {rate * 100.0:+.4f} %/s) passed {limit * 100.0:.0f} % (the EDS alarm zone, eds.toml [zones]): "
                   f"no correction factor; excluded from the diagnosis; a control sensor runs on its substitute; "
                   f"replace it: {self.knowledge.maintenance(sensor)}", message=True, classification="sensor_failure",
                   failure="drift", error=error, drift_rate=rate)

    # ------------------------------------------------------------------ every cycle
    def _drift_step(self, t: float, events) -> None:
        """Tracked sensors: the factor follows the line while it may; held beyond; failed past the limit."""
        if self._drift_skip_next:  # the cycle after a factor was removed: its reading steps by it
            self._drift_skip_next = False
            self._skip_rate = True
        for sensor, tr in list(self._drift.tracks.items()):
            if tr.state not in ("tracking", "held") or sensor not in self.correction_factors:
                continue
            was = tr.state
            e = self._drift.compensation(sensor, t)
            if e is None:
                if was == "tracking" and tr.state == "held" and (sensor, "held") not in self._drift_told:
                    self._drift_told.add((sensor, "held"))
                    self._emit(events, t, "UDS", "drift_held", sensor, "warning",
                               f"{self._label(sensor)}: the drift line has run past its evidence (no confirmation "
                               f"since {max(tr.observations[-1].time, tr.confirmed):.0f} s): factor held at "
                               f"{self.correction_factors[sensor]:.4f}", message=True)
                continue
            if abs(e) >= self._drift_limit(sensor):
                self._drift_failed(t, sensor, e, events)
                continue
            cf = 1.0 / (1.0 + e)
            if math.isfinite(cf) and abs(cf - 1.0) <= self.config.max_deviation:
                self.correction_factors[sensor] = cf

    def drift_summary(self) -> dict[str, dict]:
        """Per drifting sensor what the EDS knows (summary.json ``drifts``)."""
        out = self._drift.summary()
        for s, d in out.items():
            d["failure_limit_pct"] = 100.0 * self._drift_limit(s)
        return out
