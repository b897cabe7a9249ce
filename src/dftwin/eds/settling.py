"""Is a sensor bias confirmed while the engine still settles after a load change?

The DD reference is steady-state. After the end of a loading ramp the slow loops (in gas mode the
EWG controller, the turbocharger, the exhaust temperatures) creep for tens of seconds
(``data/eds.toml [hypotheses.settle_after_load_change]``), and their settling pattern may look like
a sensor fault for a moment. A sensor bias, on the other hand, gives a constant error from the
first settled window on: a fault that started before, during or after the ramp is as large at the
end of the ramp as later. So, while the engine settles, the EDS acts on one thing only: a single
sensor that wins the hypothesis test, isolated, and whose fitted error agrees within
``max(theta_fraction x |theta|, 3 sigma)`` with its own isolated fit at least ``confirm`` seconds
earlier in the same settling period (``data/eds.toml [settling]``). A decaying settling pattern
with the 10-20 s time constants of the EWG loop changes by 25-40 % in 5 s; a bias not at all.

The evidence must keep pointing at that sensor in between. A judgement whose best explanation
still contains the sensor (a set of it with another sensor, or its own fit not yet isolated: the
EWG opening's unsettled-operation term switches on and off from window to window while the
turbocharger creeps, which makes a multiple-fault set or the consistency test flip for a few
cycles; campaign seed 2028, C2028-0133) neither confirms nor breaks the chain. A judgement that
finds nothing (no detection), or whose best explanation does not contain the sensor (another
sensor, a degradation, the reference), starts it again. So does a new load change: every
settling period is confirmed on its own evidence.

Everything else (several sensors, a degradation, "unexplained") waits, silently, for the settled
engine (docs/eds.md "Settling after a load change").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ..errors import DataFileError
from ..tomlio import finite_number

__all__ = ["SettlingConfirmation", "load_settling_confirmation"]


@dataclass
class SettlingConfirmation:
    """The confirmation of a single-sensor fault while the engine settles.

    Parameters
    ----------
    confirm : float
        Time between the fit confirmed and the fit confirming it [s].
    theta_fraction : float
        Relative agreement of the two fitted errors [-] (or 3 sigma of the newer fit, whichever is larger).
    """

    confirm: float = 5.0
    theta_fraction: float = 0.1
    _period: float | None = field(default=None, init=False, repr=False)
    _sensor: str | None = field(default=None, init=False, repr=False)
    _fits: list = field(default_factory=list, init=False, repr=False)  # (time [s], theta [-]) of the sensor's isolated fits

    def reset(self) -> None:
        """Forget the chain of fits."""
        self._sensor = None
        self._fits = []

    @property
    def sensor(self) -> str | None:
        """The sensor the chain of isolated fits points at (None: no chain)."""
        return self._sensor

    def observe(self, t: float, period: float, dec) -> bool:
        """One judgement while settling; True when it confirms a single-sensor fault.

        Parameters
        ----------
        t : float
            Engine time [s].
        period : float
            Start of the settling period: the time of the last demanded-load change [s].
        dec : dftwin.eds.hypotheses.Decision
            The judgement (``detected``, ``isolated``, ``best`` with ``kind``, ``targets``,
            ``theta`` and ``sigma``).
        """
        if period != self._period:
            self._period = period
            self.reset()
        best = dec.best
        if best is None or not dec.detected or not best.theta:
            self.reset()
            return False
        targets = tuple(best.targets) if best.kind in ("sensor", "sensors") else ()
        if dec.isolated and best.kind == "sensor":
            name = targets[0]
            th, sg = float(best.theta[0]), float(best.sigma[0])
            if name != self._sensor:
                self.reset()
                self._sensor = name
            fits = self._fits
            fits.append((t, th))
            old = [i for i, (t0, _) in enumerate(fits) if t - t0 >= self.confirm - 1e-9]
            if not old:
                return False
            del fits[: old[-1]]  # keep the latest fit old enough and the newer ones
            return abs(th - fits[0][1]) <= max(self.theta_fraction * abs(th), 3.0 * sg)
        if self._sensor is not None and self._sensor in targets:
            return False  # the evidence still contains the sensor: neither confirms nor breaks the chain
        self.reset()
        return False


def load_settling_confirmation(raw: Mapping, where: str) -> SettlingConfirmation:
    """The confirmation from the ``[settling]`` table of the EDS settings (defaults without it).

    Raises
    ------
    DataFileError
        A field out of range (the message names it and the allowed range).
    """
    tab = raw.get("settling", {})
    w = f"{where} [settling]"
    if not isinstance(tab, Mapping):
        raise DataFileError(f"{w}: not a table; allowed: a table with confirm, theta_fraction")
    kw = {}
    if "confirm" in tab:
        kw["confirm"] = finite_number(tab, "confirm", w, lo=0.5, hi=60.0, error=DataFileError)
    if "theta_fraction" in tab:
        kw["theta_fraction"] = finite_number(tab, "theta_fraction", w, lo=0.0, hi=1.0, error=DataFileError)
    return SettlingConfirmation(**kw)
