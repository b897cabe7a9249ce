"""Estimated health index of the degradable components, from the EDS's own judgements.

Every judgement in which a degradation hypothesis explains the residuals best
(alone, or beside a sensor fault) gives an estimate of that component's
severity ``theta`` (the fraction of its healthy figure lost, data/degradations.toml)
with its 1-sigma. :class:`HealthTracker` keeps, per component, the latest
estimate, its history (one point per ``interval`` of engine time) and the
least-squares trend of the history, so that a slow degradation shows as a
rising severity *before* it is large enough to be alarmed (eds.toml
``[hypotheses] min_degradation_fraction``). The twin's true health is in the
summary's ``degradations_true``; this is what the EDS can tell from the sensors.
"""

from __future__ import annotations

import math

import numpy as np


class HealthTracker:
    """Per-component severity estimates over a run.

    Parameters
    ----------
    interval : float
        Shortest engine time between two stored history points [s].
    max_points : int
        History length kept per component (the oldest points are dropped).
    """

    def __init__(self, interval: float = 5.0, max_points: int = 500) -> None:
        self.interval = float(interval)
        self.max_points = int(max_points)
        self._hist: dict[str, list[tuple[float, float, float]]] = {}
        self._alarmed: dict[str, float] = {}

    def observe(self, t: float, component: str, severity: float, sigma: float) -> None:
        """Record an estimate: ``severity`` [-] and its 1-sigma [-] at engine time ``t`` [s]."""
        if not (math.isfinite(severity) and math.isfinite(t)):
            return
        h = self._hist.setdefault(component, [])
        if h and t - h[-1][0] < self.interval:
            h[-1] = (h[-1][0], float(severity), float(sigma))  # the latest estimate of this interval
            return
        h.append((float(t), float(severity), float(sigma)))
        if len(h) > self.max_points:
            del h[0]

    def alarmed(self, t: float, component: str) -> None:
        """Note the time [s] the EDS alarmed ``component`` as degraded."""
        self._alarmed.setdefault(component, float(t))

    def summary(self) -> dict[str, dict]:
        """Per component: ``health`` (1 - latest severity) [-], ``severity`` and ``severity_sigma`` [-],
        ``first_seen`` and ``last_seen`` [s], ``trend_per_s`` (least-squares slope of the severity
        history [1/s], None with fewer than 3 points), ``alarmed_at`` [s] (None: not alarmed),
        ``history`` ([t, severity] pairs)."""
        out = {}
        for comp, h in self._hist.items():
            t = np.array([p[0] for p in h])
            s = np.array([p[1] for p in h])
            slope = None
            if t.size >= 3 and np.ptp(t) > 0:
                slope = float(np.polyfit(t, s, 1)[0])
            out[comp] = {"health": round(1.0 - float(s[-1]), 6), "severity": round(float(s[-1]), 6),
                         "severity_sigma": round(h[-1][2], 6) if math.isfinite(h[-1][2]) else None,
                         "first_seen": float(t[0]), "last_seen": float(t[-1]),
                         "trend_per_s": None if slope is None else float(f"{slope:.4g}"),
                         "alarmed_at": self._alarmed.get(comp),
                         "history": [[round(float(a), 2), round(float(b), 6)] for a, b in zip(t, s)]}
        return out
