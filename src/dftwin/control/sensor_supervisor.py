"""Supervision of the ECS control sensors: validation, hunting, substitutes.

Every control step :class:`ControlSensorSupervisor` checks the governor's
primary speed reading against the 2-of-3 vote of the independent pickups
(:mod:`dftwin.control.speed_pickups`) and the charge air pressure reading
against its expected value (the DD reference when the EDS runs, else the ECS
boost table in gas mode or the load curve of ``data/protection.toml`` in
diesel mode), with :class:`dftwin.control.sensor_validation.ControlSensorCheck`.
It also watches the governor and EWG loops for hunting
(:mod:`dftwin.control.hunting`) and blames the loop's sensor when its reading
lags the engine.

Once a control sensor is failed the ECS runs on its substitute: the speed
vote; for the boost, the pressure the turbocharger speed gives
(``p0 + c N^2``, ``c`` learned while the reading was healthy) when it lies
within ``plausible_band`` of the expected boost, else the expected boost. Where no substitute is trustworthy (the speed
pickups disagree and the primary is failed) :attr:`safe_stop` asks for the
class-rule safe state (shutdown: IACS UR M3 requires the engine to be stopped
safely on loss of speed control; Wärtsilä UNIC: speed measurement failure of
all pickups -> shutdown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..signals import SIGNALS
from .hunting import LagMeter, LimitCycleDetector
from .protection_config import load_protection_config
from .sensor_validation import ControlSensorCheck
from .speed_pickups import IndependentSpeedPickups

SPEED = "engine_speed"
BOOST = "charge_air_pressure"


@dataclass
class SensorFailure:
    """A control sensor declared failed (one per sensor, latched)."""

    time: float
    signal: str
    kind: str
    deviation: float
    detail: str


class ControlSensorSupervisor:
    """Control-sensor validation and substitutes of one engine.

    Parameters
    ----------
    dt : float
        Control step [s].
    seed : int
        Seed of the independent pickups' noise.
    gas_boost_table : callable
        Gas-mode boost target over load [bar] (the ECS table).
    config : dict, optional
        Parsed ``protection.toml`` (default: the shipped file).
    """

    def __init__(self, dt: float, seed: int, gas_boost_table, config: dict | None = None) -> None:
        cfg = config or load_protection_config()
        self.config = cfg
        sv, bv, hu = cfg["speed_validation"], cfg["boost_validation"], cfg["hunting"]
        self.rated = float(sv["rated"])
        self.pickups = IndependentSpeedPickups(cfg["speed_pickups"], self.rated, seed)
        self.checks = {
            SPEED: ControlSensorCheck(SPEED, sv, SIGNALS[SPEED].range, dt),
            BOOST: ControlSensorCheck(BOOST, bv, SIGNALS[BOOST].range, dt),
        }
        self._gas_table = gas_boost_table
        be = cfg["boost_estimate"]
        self._diesel_load = np.asarray(be["load"], float)
        self._diesel_boost = np.asarray(be["diesel"], float)
        self.speed_hunt = LimitCycleDetector(hu["window"], hu["speed_crossings"], hu["speed_amplitude"] * self.rated)
        self.ewg_hunt = LimitCycleDetector(hu["window"], hu["ewg_crossings"], hu["ewg_amplitude"])
        self.lag = LagMeter(int(round(float(hu["lag_window"]) / dt)), int(round(float(hu["lag_step"]) / dt)))
        self.lag_ratio = float(hu["lag_ratio"])
        self._ewg_mean: float | None = None
        self._ewg_tau = float(hu["window"]) / 2.0
        self.dt = float(dt)
        # boost substitute from the turbocharger speed: p = p0 + c * N^2 (compressor pressure rise ~ N^2),
        # c learned while the boost reading is healthy
        tb = cfg["boost_from_turbocharger"]
        self._p0 = float(tb["inlet_pressure"])
        self._c_tau = float(tb["learn_time"])
        self._c_band = float(tb["plausible_band"])
        self._boost_c: float | None = None
        #: A commanded transient is under way: the boost is judged against p0 + c N^2 (_transient_boost).
        self._in_transient = False
        self.boost_substitute_source = ""
        self.failures: list[SensorFailure] = []
        self.substitutes: dict[str, float] = {}
        self.speed_vote = math.nan
        self.speed_vote_ok = True
        self.expected_boost = math.nan
        self.safe_stop = False
        self.governor_hunting_unexplained = False

    # ------------------------------------------------------------------ state
    def failed(self, signal: str) -> bool:
        """True once ``signal`` is declared failed."""
        c = self.checks.get(signal)
        return c is not None and c.failed is not None

    def status(self, signal: str) -> str:
        """``"failed"`` or ``"ok"``."""
        return "failed" if self.failed(signal) else "ok"

    def boost_estimate(self, load: float, gas_mode: bool) -> float:
        """Load-based expected boost [bar] without the DD reference."""
        if gas_mode:
            return float(self._gas_table(load))
        return float(np.interp(load, self._diesel_load, self._diesel_boost))

    def _boost_substitute(self, tc: float, expected: float) -> float:
        """Substitute boost [bar]: from the turbocharger speed when plausible, else the expected value.

        The turbocharger-speed relation is learned online from the boost reading; a failure found
        only after a while (frozen, not following, discrepancy) may have been there while it was
        learned, so only an instant failure (wire break, out of range, not a number, rate) keeps it.
        """
        learned_on_good_readings = self.checks[BOOST].failed in ("wire_break", "out_of_range", "non_finite", "rate")
        if learned_on_good_readings and self._boost_c is not None and math.isfinite(tc) and tc > 0.0:
            sub = self._p0 + self._boost_c * tc * tc
            if math.isfinite(expected) and abs(sub / expected - 1.0) <= self._c_band:
                self.boost_substitute_source = "turbocharger speed"
                return sub
        self.boost_substitute_source = "expected value"
        return expected

    def _transient_boost(self, known: bool, tc: float, expected: float) -> float | None:
        """The boost a commanded transient gives [bar], None outside one; NaN: no model (not judged).

        A fuel move the ECS commands (the rack cut while the failed speed reading is substituted,
        campaign seed 2028 C2028-0504: the engine fell to 300 rpm at 94 % load, the healthy boost
        to 2.26 bar against 4.20 expected, "charge_air_pressure discrepancy") takes the engine far
        from the operating point the expected boost describes. From the move until its turbocharger
        relation ``p0 + c N^2`` (learned on the healthy reading before, frozen meanwhile) agrees with
        the expected boost again within ``follow_settle_band`` (the engine has recovered), the
        reading is judged against that relation: it follows the transient (C2028-0504: 2.12 bar
        predicted at 9 330 rpm for 2.26 bar read), a frozen or failed reading departs from it.
        """
        if known:
            self._in_transient = True
        if not self._in_transient:
            return None
        if self._boost_c is None or not (math.isfinite(tc) and tc > 0.0):
            sub = math.nan
        else:
            sub = self._p0 + self._boost_c * tc * tc
        if not known and math.isfinite(sub) and math.isfinite(expected) and expected > 0.0 and \
                abs(sub / expected - 1.0) <= self.checks[BOOST].follow_settle_band:
            self._in_transient = False
            return None
        return sub

    def declare_failed(self, t: float, signal: str, kind: str, deviation: float, detail: str) -> SensorFailure | None:
        """Declare a control sensor failed on outside evidence (the EDS: a drift past its limit).

        From the next step the ECS runs on the substitute (speed: the pickups' vote; boost: the
        expected value, the turbocharger-speed relation having been learned on the drifting
        reading). Returns the failure, or None when ``signal`` is no control sensor or failed already."""
        c = self.checks.get(signal)
        if c is None or c.failed is not None:
            return None
        c._fail(kind, deviation, detail)
        if signal == SPEED and math.isfinite(self.speed_vote):
            self.substitutes[SPEED] = self.speed_vote
        elif signal == BOOST and math.isfinite(self.expected_boost):
            self.boost_substitute_source = "expected value"
            self.substitutes[BOOST] = self.expected_boost
        f = SensorFailure(t, signal, kind, deviation, detail)
        self.failures.append(f)
        return f

    # ------------------------------------------------------------------ update
    def update(self, t: float, measured: dict, true_speed: float, *, load: float, gas_mode: bool,
               speed_setpoint: float, boost_reference: float = math.nan, ewg: tuple[float, float] | None = None,
               ewg_follows: bool = True, plant_normal: bool = True, fuel_limited: bool = False,
               known_transient: bool = False) -> list[SensorFailure]:
        """Validate the control readings of one step.

        Parameters
        ----------
        t : float
            Engine time [s].
        measured : dict
            Sensor readings after the FOS [signal units].
        true_speed : float
            Shaft speed [rpm] (read by the independent pickups with their noise).
        load : float
            Load the engine takes [% MCR].
        gas_mode : bool
            Fuel mode.
        speed_setpoint : float
            Governor target [rpm].
        boost_reference : float, optional
            DD-model reference of the charge air pressure [bar] (NaN: use the
            load-based estimate).
        ewg : (float, float), optional
            EWG (command, position) [%] (gas mode hunting check).
        ewg_follows : bool
            False while the EWG actuator is known not to follow its command.
        plant_normal : bool
            False while an actuator fault is known (the load-based expected
            boost then says nothing about the sensor).
        fuel_limited : bool
            True while the governor's fuel command sits on the boost (air-fuel) limiter: an
            engine below its speed because of it is the boost reading's own doing (a reading
            frozen low starves the engine), so the boost is still judged against its expected
            value.
        known_transient : bool
            True while the ECS itself commands a fuel move it knows the cause of (the speed source
            substituted, the limiter load share, a fuel-mode transfer;
            :meth:`dftwin.control.actuator_watch.ActuatorWatch.commanded_move`): from then until the
            engine is back where the expected boost describes it, the boost is judged against the
            turbocharger-speed relation ``p0 + c N^2`` learned before (:meth:`_transient_boost`).

        Returns
        -------
        list of SensorFailure
            The failures declared at this step.
        """
        new: list[SensorFailure] = []
        self.pickups.read(true_speed)
        n = measured.get(SPEED, math.nan)
        sc = self.checks[SPEED]
        vote, ok = self.pickups.vote(n, sc.failed is None)
        self.speed_vote, self.speed_vote_ok = vote, ok
        kind = sc.update(t, n, vote, self.rated, ok)
        if kind:
            new.append(SensorFailure(t, SPEED, kind, sc.deviation, sc.detail))
        # governor loop: a reading that lags the shaft (delay) makes the governor hunt
        if sc.failed is None and ok:
            self.lag.update(n, vote)
            hunting = self.speed_hunt.update(t, vote, speed_setpoint)
            if self.lag.spread() > 0.5 * self.speed_hunt.amplitude:
                r, moving = self.lag.ratio()
                if moving > self.speed_hunt.amplitude and r > self.lag_ratio:
                    kind = "hunting" if self.speed_hunt.reversals >= 1 else "lag"
                    sc._fail(kind, (n - vote) / self.rated,
                             f"the reading does not follow the shaft: median|change of reading - change of vote| / median|change of "
                             f"vote| over {self.lag.h * self.dt:g} s = {r:.2f} > "
                             f"{self.lag_ratio:g} over {self.lag.n * self.dt:g} s while the shaft speed keeps changing by "
                             f"{moving:.2g} rpm per {self.lag.h * self.dt:g} s (median; {self.speed_hunt.reversals} reversals): a delayed reading, "
                             "the governor loop hunts on it")
                    new.append(SensorFailure(t, SPEED, kind, sc.deviation, sc.detail))
                elif hunting:
                    self.governor_hunting_unexplained = True
        if sc.failed is not None:
            vote, ok = self.pickups.vote(n, False)
            self.speed_vote, self.speed_vote_ok = vote, ok
            self.substitutes[SPEED] = vote
            if not ok:
                self.safe_stop = True
        # boost
        b = measured.get(BOOST, math.nan)
        exp = boost_reference if math.isfinite(boost_reference) else self.boost_estimate(load, gas_mode)
        self.expected_boost = exp
        bc = self.checks[BOOST]
        # the expected boost holds only for an engine that runs at its speed and follows its commands
        normal = plant_normal and ok and (abs(vote / self.rated - 1.0) < 0.05 or fuel_limited)
        tc = measured.get("turbocharger_speed", math.nan)
        judged = self._transient_boost(known_transient, tc, exp)
        if judged is not None:  # a commanded transient: judged against what the turbocharger speed gives
            kind = bc.update(t, b, judged, judged, plant_normal and ok and math.isfinite(judged) and judged > 0)
        else:
            kind = bc.update(t, b, exp, exp, normal and math.isfinite(exp) and exp > 0)
        if kind:
            new.append(SensorFailure(t, BOOST, kind, bc.deviation, bc.detail))
        if bc.failed is None and gas_mode and ewg is not None:
            cmd, pos = ewg
            if math.isfinite(cmd):
                a = self.dt / self._ewg_tau
                self._ewg_mean = cmd if self._ewg_mean is None else self._ewg_mean + a * (cmd - self._ewg_mean)
                if self.ewg_hunt.update(t, cmd, self._ewg_mean) and ewg_follows:
                    bc._fail("hunting", (b - exp) / exp if exp else math.nan,
                             f"EWG loop hunting ({self.ewg_hunt.reversals} reversals of the EWG command beyond "
                             f"+-{self.ewg_hunt.amplitude:g} % in {self.ewg_hunt.window:g} s) with the EWG following "
                             "its command: the boost reading lags the engine")
                    new.append(SensorFailure(t, BOOST, "hunting", bc.deviation, bc.detail))
        if bc.failed is None:
            if normal and judged is None and math.isfinite(b) and math.isfinite(tc) and tc > 0.0 and b > self._p0:
                c_now = (b - self._p0) / (tc * tc)
                a = min(self.dt / self._c_tau, 1.0)
                self._boost_c = c_now if self._boost_c is None else self._boost_c + a * (c_now - self._boost_c)
        else:
            self.substitutes[BOOST] = self._boost_substitute(tc, exp)
        self.failures.extend(new)
        return new
