"""A corrected sensor kept under watch: is its error still growing (a drift)?

After a correction factor (CF) the EDS keeps judging the corrected reading against its
reference. Every conclusive judgement of that sensor (the same rules as any CF: the
single-sensor hypothesis clearly best, its size beyond the model uncertainty) gives one
estimate of the *raw* reading error ``e = (1 + theta) / CF_total - 1`` (``theta`` the
corrected reading's remaining error). This module keeps those estimates per sensor and
answers three questions:

* **Is it a drift?** (:meth:`DriftWatch.grows`) A new estimate larger, with the same sign,
  than an earlier one *at the same steady level* (mode and load within the load tolerance),
  by ``z`` times their combined 1-sigma. An offset fault's relative size changes with the load
  (0.3 bar is 9 % of the boost at 75 % load, 8 % at 85 %) and the reference's own error differs
  from one load to the next, so growth is only evidence of a drift where neither moved: at
  constant conditions. A sensor bias holds still there; a drift does not.
* **At what rate?** (:meth:`DriftWatch.fit`) The weighted least-squares line
  ``e(t) = e_m + r (t - t_m)`` through every estimate since the first correction, with the
  1-sigma of the rate and of the line at any time.
* **How far may the line be followed?** Between conclusive judgements the CF follows the
  fitted line (the error grows with time, not with the load), but no further ahead than the
  evidence spans: until ``t_anchor + span``, ``t_anchor`` the last estimate or the last steady
  judgement that found the corrected reading in its normal band (:meth:`DriftWatch.confirm`),
  ``span`` the time the estimates cover. Beyond that the factor is held.

An estimate that falls short of the line, against the drift, by ``z`` sigma (the sensor
stopped drifting, or the line over-ran it) ends the tracking; the estimates then restart from
that one (a sensor that stopped is a constant bias again; a resumed drift is recognised anew).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["DriftObservation", "DriftFit", "DriftTrack", "DriftWatch"]


@dataclass(frozen=True)
class DriftObservation:
    """One estimate of a sensor's raw reading error.

    Attributes
    ----------
    time : float
        When [s].
    error : float
        Raw reading error ``reading / true - 1`` [-].
    sigma : float
        Its 1-sigma [-].
    mode : int
        Fuel mode (1 diesel, 2 gas).
    load : float
        Steady load [% MCR].
    """

    time: float
    error: float
    sigma: float
    mode: int
    load: float


@dataclass(frozen=True)
class DriftFit:
    """The weighted least-squares line through a sensor's error estimates.

    Attributes
    ----------
    t_mean : float
        Weighted mean time [s].
    e_mean : float
        Error at ``t_mean`` [-].
    rate : float
        Drift rate [1/s] (multiply by 100 for %/s).
    rate_sigma : float
        1-sigma of the rate [1/s] (NaN from a single estimate).
    e_sigma : float
        1-sigma of the error at ``t_mean`` [-].
    span : float
        Time the estimates cover [s].
    """

    t_mean: float
    e_mean: float
    rate: float
    rate_sigma: float
    e_sigma: float
    span: float

    def error_at(self, t: float) -> float:
        """The line's raw error at ``t`` [-]."""
        return self.e_mean + self.rate * (t - self.t_mean)

    def sigma_at(self, t: float) -> float:
        """1-sigma of the line at ``t`` [-]."""
        rs = self.rate_sigma if math.isfinite(self.rate_sigma) else 0.0
        return math.hypot(self.e_sigma, rs * (t - self.t_mean))


def fit_line(obs: list[DriftObservation]) -> DriftFit | None:
    """Weighted least-squares line ``e(t)`` through ``obs`` (weights ``1 / sigma^2``); None when empty."""
    pts = [o for o in obs if math.isfinite(o.error) and math.isfinite(o.sigma) and o.sigma > 0.0]
    if not pts:
        return None
    w = [1.0 / (o.sigma * o.sigma) for o in pts]
    sw = sum(w)
    tm = sum(wi * o.time for wi, o in zip(w, pts)) / sw
    em = sum(wi * o.error for wi, o in zip(w, pts)) / sw
    sxx = sum(wi * (o.time - tm) ** 2 for wi, o in zip(w, pts))
    span = max(o.time for o in pts) - min(o.time for o in pts)
    if sxx <= 0.0 or len(pts) < 2:
        return DriftFit(tm, em, 0.0, math.nan, 1.0 / math.sqrt(sw), span)
    rate = sum(wi * (o.time - tm) * (o.error - em) for wi, o in zip(w, pts)) / sxx
    return DriftFit(tm, em, rate, 1.0 / math.sqrt(sxx), 1.0 / math.sqrt(sw), span)


@dataclass
class DriftTrack:
    """What is known of one corrected sensor's error over time.

    Attributes
    ----------
    sensor : str
    observations : list of DriftObservation
        The estimates since the first correction (or since the drift stopped).
    recognised : float or None
        When the error was first found growing at constant conditions [s].
    state : str
        ``"watching"`` (corrected, not found drifting), ``"tracking"`` (the CF follows the
        line), ``"held"`` (the line is beyond its evidence: the CF held), ``"stopped"`` (an
        estimate fell short of the line: the drift stopped; a constant CF again), ``"failed"``
        (the accumulated drift passed its limit: no CF, a substitute or the safe state).
    confirmed : float
        Last steady judgement that found the corrected reading in its normal band [s].
    """

    sensor: str
    observations: list[DriftObservation] = field(default_factory=list)
    recognised: float | None = None
    state: str = "watching"
    confirmed: float = -math.inf
    failed_at: float | None = None
    updates: int = 0
    peak_error: float = 0.0

    def fit(self) -> DriftFit | None:
        """The line through the estimates (None without any)."""
        return fit_line(self.observations)

    def horizon(self) -> float:
        """Time up to which the line may be followed [s] (``t_anchor + span``)."""
        f = self.fit()
        if f is None or not self.observations:
            return -math.inf
        anchor = max(self.observations[-1].time, self.confirmed)
        return anchor + f.span


class DriftWatch:
    """Error estimates of the corrected sensors and the drift decisions on them.

    Parameters
    ----------
    z : float
        Significance of a growth (or of a shortfall against the line) in combined 1-sigma [-].
    load_tolerance : float
        Two estimates are at the same steady level when their loads differ by at most this
        [% MCR] (and the mode is the same).
    """

    def __init__(self, z: float = 3.0, load_tolerance: float = 1.0) -> None:
        if not (math.isfinite(z) and z > 0.0):
            raise ValueError(f"z = {z!r} must be a positive number")
        self.z = float(z)
        self.load_tolerance = float(load_tolerance)
        self.tracks: dict[str, DriftTrack] = {}

    # ------------------------------------------------------------------ queries
    def track(self, sensor: str) -> DriftTrack | None:
        return self.tracks.get(sensor)

    def drifting(self, sensor: str) -> bool:
        """True once ``sensor``'s error was found growing (whatever its state now)."""
        tr = self.tracks.get(sensor)
        return tr is not None and tr.recognised is not None

    def off_again(self, sensor: str, theta: float, factor: float | None) -> bool:
        """True when corrected ``sensor`` (factor in force ``factor``) is off by ``theta`` the way its raw error was."""
        tr = self.tracks.get(sensor)
        if factor is None or tr is None or not tr.observations:
            return False
        return theta * tr.observations[-1].error > 0.0

    def grows(self, sensor: str, t: float, error: float, sigma: float, mode: int, load: float) -> DriftObservation | None:
        """The earlier estimate at the same level that ``error`` outgrows significantly, or None.

        ``error`` [-] is a new estimate of the raw reading error (1-sigma ``sigma``) at ``t`` [s]
        in ``mode`` at ``load`` [% MCR]."""
        tr = self.tracks.get(sensor)
        if tr is None or not (math.isfinite(error) and math.isfinite(sigma)):
            return None
        for o in reversed(tr.observations):
            if o.mode != mode or abs(o.load - load) > self.load_tolerance or o.time >= t:
                continue
            if o.error * error > 0.0 and abs(error) - abs(o.error) >= self.z * math.hypot(sigma, o.sigma):
                return o
        return None

    def short_of_line(self, sensor: str, t: float, error: float, sigma: float) -> bool:
        """True when a tracked sensor's new estimate falls short of its line, against the drift, by z sigma."""
        tr = self.tracks.get(sensor)
        if tr is None or tr.state != "tracking":
            return False
        f = tr.fit()
        if f is None or f.rate == 0.0:
            return False
        shortfall = (error - f.error_at(t)) * math.copysign(1.0, f.rate)
        return shortfall <= -self.z * math.hypot(sigma, f.sigma_at(t))

    # ------------------------------------------------------------------ updates
    def observe(self, sensor: str, t: float, error: float, sigma: float, mode: int, load: float) -> DriftTrack:
        """Add an estimate (a correction factor was set from it)."""
        tr = self.tracks.setdefault(sensor, DriftTrack(sensor))
        tr.observations.append(DriftObservation(float(t), float(error), float(sigma), int(mode), float(load)))
        if abs(error) > abs(tr.peak_error):
            tr.peak_error = float(error)
        if tr.recognised is not None:
            tr.updates += 1
        return tr

    def recognise(self, sensor: str, t: float) -> DriftTrack:
        """Mark ``sensor`` as drifting from ``t`` [s]: its CF follows the line from now on."""
        tr = self.tracks[sensor]
        if tr.recognised is None:
            tr.recognised = float(t)
        tr.state = "tracking"
        return tr

    def stop(self, sensor: str, keep_last: bool = True) -> None:
        """The drift stopped: a constant bias again; the estimates restart from the newest."""
        tr = self.tracks.get(sensor)
        if tr is None:
            return
        tr.state = "stopped"
        tr.observations = tr.observations[-1:] if keep_last else []

    def confirm(self, t: float) -> None:
        """A steady judgement found every corrected reading within its normal band at ``t`` [s]."""
        for tr in self.tracks.values():
            if tr.state in ("tracking", "held"):
                tr.confirmed = float(t)

    def fail(self, sensor: str, t: float) -> None:
        tr = self.tracks.get(sensor)
        if tr is not None:
            tr.state = "failed"
            tr.failed_at = float(t)

    def forget(self, sensor: str) -> None:
        """The factor was withdrawn (the sensor reads true again): nothing more to watch."""
        tr = self.tracks.get(sensor)
        if tr is not None and tr.state != "failed":
            del self.tracks[sensor]

    def compensation(self, sensor: str, t: float) -> float | None:
        """The raw error the CF should cancel at ``t`` [-] while the line may be followed, else None."""
        tr = self.tracks.get(sensor)
        if tr is None or tr.state not in ("tracking", "held"):
            return None
        f = tr.fit()
        if f is None or not math.isfinite(f.rate_sigma):
            return None
        if t > tr.horizon():
            tr.state = "held"
            return None
        tr.state = "tracking"
        return f.error_at(t)

    def summary(self) -> dict[str, dict]:
        """Per sensor found drifting: what the EDS knows (for summary.json)."""
        out = {}
        for s, tr in self.tracks.items():
            if tr.recognised is None:
                continue
            f = tr.fit()
            last = tr.observations[-1] if tr.observations else None
            out[s] = {
                "recognised": tr.recognised, "state": tr.state, "updates": tr.updates,
                "rate_pct_per_s": None if f is None else 100.0 * f.rate,
                "rate_sigma_pct_per_s": None if f is None or not math.isfinite(f.rate_sigma) else 100.0 * f.rate_sigma,
                "last_error_pct": None if last is None else 100.0 * last.error,
                "peak_error_pct": 100.0 * tr.peak_error,
                "failed_at": tr.failed_at,
            }
        return out
