"""Does the boost reading follow the engine when the EWG test moves it?

The EWG test (paper U-2 (b)-(c)) drives the exhaust waste gate from the opening the boost loop
chose to the DD reference opening. The true charge air pressure then moves with the turbocharger
in a few seconds, and a live boost transmitter moves with it. A *late* reading (a delayed or slow
transmitter, a damped impulse line) stays where it was; a test that waits long enough sees the
late reading arrive and mistakes its arrival for a bias (campaign seed 2027, C2027-0237: a 22 s
delay earned a factor of 0.958). A test that stops early misses real biases while the turbocharger
and the exhaust temperatures still creep (a +2.6 % boost gain at 87 % gas load, adversarial
redraw PF1-14: not corrected in the 13 s window).

The turbocharger speed is an independent witness: the compressor pressure rise grows with the
square of its speed, ``p - p_in = c N^2`` (``data/protection.toml [boost_from_turbocharger]``), so

``dp / p = 2 (1 - p_in / p) dN / N``

for the relative changes since the EWG was imposed, whatever the (unknown, few-percent) gain of
either reading. Once the turbocharger speed reading has moved by ``witness_move`` the boost reading
must show, ``grace`` seconds later, ``follow_ratio`` of the change the witness then predicts (the receiver
fills in well under a second; the two readings pass through the same moving average). Then:

- ``"follows"``: the reading is live; the test may wait as long as the judgement after a gas load
  change does (``[hypotheses.settle_after_load_change] gas``) for the turbocharger and the
  exhaust temperatures to settle at the imposed opening;
- ``"late"``: the reading does not follow the engine: no correction factor (a delay is not a bias);
  the EDS reports the sensor reading late;
- ``"inconsistent"`` (the reading moved as far against the witness): a live boost reading cannot
  oppose the compressor, so the reading shows an earlier state of the engine (a delay longer than
  the loop's drift: campaign seed 3001 C3001-0255, 27.5 s, had earned a factor of 0.982) or the
  turbocharger speed reading is wrong; the evidence is not conclusive: treated as ``"late"``;
- ``None`` (the witness never moved enough, e.g. the loop's opening was already near the
  reference): the test keeps its ordinary window.

Numbers: ``data/eds.toml [ewg_test]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ..errors import DataFileError
from ..tomlio import finite_number

__all__ = ["BoostFollowCheck", "load_boost_follow_check"]


@dataclass
class BoostFollowCheck:
    """Follow test of the boost reading against the turbocharger speed reading.

    Parameters
    ----------
    inlet_pressure : float
        Compressor inlet pressure ``p_in`` [bar abs].
    witness_move : float
        Relative change of the turbocharger speed reading that counts as a move [-].
    follow_ratio : float
        Share of the predicted relative boost change the reading must show [-].
    grace : float
        Time the boost reading has to show it, from the witness's move [s].
    """

    inlet_pressure: float
    witness_move: float
    follow_ratio: float
    grace: float

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """No test running."""
        self._p0 = self._n0 = math.nan
        self._t_move: float | None = None
        self.verdict: str | None = None
        self.witness_change = math.nan  # relative change of the turbocharger speed reading [-]
        self.expected_change = math.nan  # relative boost change the witness predicts [-]
        self.reading_change = math.nan  # relative change of the boost reading [-]

    @property
    def pending(self) -> bool:
        """The witness has moved and the boost reading's grace time is running (no verdict yet)."""
        return self._t_move is not None and self.verdict is None

    def start(self, p: float, n: float) -> None:
        """The EWG is imposed now.

        Parameters
        ----------
        p : float
            Moving-averaged boost reading [bar abs].
        n : float
            Moving-averaged turbocharger speed reading [rpm].
        """
        self.reset()
        if math.isfinite(p) and math.isfinite(n) and p > self.inlet_pressure and n > 0.0:
            self._p0, self._n0 = float(p), float(n)

    def update(self, t: float, p: float, n: float) -> str | None:
        """One EDS cycle while the EWG is imposed; returns the verdict so far.

        Parameters
        ----------
        t : float
            Time [s].
        p, n : float
            Moving-averaged boost [bar abs] and turbocharger speed [rpm] readings.
        """
        if self.verdict is not None or not math.isfinite(self._p0) or not (math.isfinite(p) and math.isfinite(n)):
            return self.verdict
        dn = n / self._n0 - 1.0
        dp = p / self._p0 - 1.0
        if self._t_move is None:
            if abs(dn) < self.witness_move:
                return None
            self._t_move = t
        expected = 2.0 * (1.0 - self.inlet_pressure / self._p0) * dn
        share = dp / expected if expected != 0.0 else 0.0
        self.witness_change, self.expected_change, self.reading_change = dn, expected, dp
        if t - self._t_move >= self.grace:
            # judged once, at the end of the grace time, when the witness has moved by its full step: at the
            # instant it first moves by witness_move the predicted change (~0.5 %) is no larger than the
            # reading's own wander (a late reading of a drifting loop passed on one sample, C3001-0255)
            if share >= self.follow_ratio:
                self.verdict = "follows"
            else:
                # late: the reading stayed where it was; "inconsistent": it moved as far the other way
                self.verdict = "late" if abs(dp) < self.follow_ratio * abs(expected) else "inconsistent"
        return self.verdict


def load_boost_follow_check(raw: Mapping, where: str) -> BoostFollowCheck | None:
    """The check from the ``[ewg_test]`` table of the EDS settings (None without the table: the
    EWG test then keeps its ordinary window and never waits longer).

    Raises
    ------
    DataFileError
        A missing or out-of-range field (the message names it and the allowed range).
    """
    if "ewg_test" not in raw:
        return None
    tab = raw["ewg_test"]
    w = f"{where} [ewg_test]"
    if not isinstance(tab, Mapping):
        raise DataFileError(f"{w}: not a table; allowed: a table with inlet_pressure, witness_move, follow_ratio, grace")
    return BoostFollowCheck(
        inlet_pressure=finite_number(tab, "inlet_pressure", w, lo=0.5, hi=2.0, error=DataFileError),
        witness_move=finite_number(tab, "witness_move", w, lo=1e-4, hi=0.2, error=DataFileError),
        follow_ratio=finite_number(tab, "follow_ratio", w, lo=0.05, hi=1.0, error=DataFileError),
        grace=finite_number(tab, "grace", w, lo=0.1, hi=30.0, error=DataFileError),
    )
