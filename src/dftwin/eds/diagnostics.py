"""The engine diagnostics system (EDS) of one engine: :class:`EngineDiagnostics`.

One call of :meth:`EngineDiagnostics.update` per EDS cycle (default 0.1 s):

1. DD reference at the current operating conditions (``model.predict_one``).
2. Sensor failure checks on the raw readings (missing, NaN, out of range,
   implausible rate, frozen), actuator command-following checks.
3. Moving average of the readings (``average_window``), EC (eq. 4), RD
   (eq. 5), zone (normal / warning / alarm) of every active parameter.
4. Steady-state test; during transients no judgement (one event on entering,
   one on leaving).
5. At steady state, when some parameter has left its normal band: the competing
   hypotheses (:mod:`dftwin.eds.hypotheses`): residuals over the steady window with
   their covariance (sensor noise, the reference's own error, unsettled operation),
   weighted least squares fits of the twin's signatures (sensor biases, several
   sensors together, degradations, "reference uncertain"), chi-square detection,
   isolation by a likelihood-ratio margin; a CF only for a sensor-bias winner, from
   its fitted size (the gas-mode boost sensor after the EWG test of paper U-2);
   otherwise one "unexplained" warning per episode; the paper's all-parameters rule
   as the mechanical fallback; confirmation when every active parameter is back in
   its normal band after corrections.

The control state is two state machines (:mod:`dftwin.eds.state`): ``judgement`` (no
reference / transient / steady) and ``episode`` (watching / diagnosing / corrected / EWG test),
each transition one row of a table with a named guard, logged as it is taken.

See ``docs/eds.md`` for the flowchart in words and the state diagram.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from typing import Protocol

import numpy as np

from ..signals import MODE_NAMES, MONITORED, SIGNALS
from .config import EdsConfig, ExpertKnowledge, load_eds_config, load_expert_knowledge
from .failures import (
    FAILURE_KINDS,
    FAILURE_WORDS,
    MISSING,
    NAN,
    ActuatorMonitor,
    SensorFailureDetector,
)
from .drift_correction import DriftCorrection
from .hypotheses import EvidenceTrend, decide, load_hypothesis_config, signature_validated
from .health import HealthTracker
from .isolation import is_mechanical
from .lag import LagMonitor
from .monitoring import ZONE_NAMES, RingBuffer, ZoneRing
from .noise_check import noise_test_from_config
from .speed_cf_check import recheck_held_speed_cf, vet_speed_cf
from .signatures import load_shipped
from .state import (
    EPISODE_TRANSITIONS,
    JUDGEMENT_TRANSITIONS,
    Episode,
    Judgement,
    StateMachine,
    judgement_target,
    judgement_trigger,
)
from .ewg_follow import load_boost_follow_check
from .settling import load_settling_confirmation
from .low_load import load_onset_covariances, onset_terms
from .steady import SteadyDetector

#: The EWG actuator the UDS can impose.
EWG = "waste_gate_valve"
#: Detection classifications.
CLASSIFICATIONS = ("sensor_abnormality", "sensor_failure", "actuator_fault", "mechanical_failure")

_NAN = math.nan
_EPS = 1e-9


class ReferenceModel(Protocol):
    """What the EDS needs of the DD model (or any reference, e.g. a test fake)."""

    def predict_one(self, conditions: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]: ...


def _pct(x: float) -> str:
    return f"{x * 100.0:+.1f} %"


class _Episode:
    """State of one fault episode (from the deviation onset to the all-normal steady state)."""

    def __init__(self) -> None:
        self.onset: float | None = None
        self.announced: str | None = None      # sensor of the last detection message
        self.corrected: dict[str, float] = {}  # sensor -> product of factors applied this episode
        self.actions: dict[str, int] = {}
        self.excluded: set[str] = set()
        self.mechanical = False
        self.notices: set[str] = set()
        self.announced_set: set[str] = set()  # sensors detected this episode (one detection per cause)
        self.unexplained_sent = False


_CONDITION_KEYS = ("load", "mode", "ambient_temperature", "air_cooler_coolant_temperature", "gvu_gas_pressure",
                   "diesel_lhv", "gas_lhv")


class EngineDiagnostics(DriftCorrection):
    """The EDS of one engine.

    Parameters
    ----------
    model : ReferenceModel
        The DD model: ``predict_one(conditions) -> (values, std)``.
    config : mapping, str, Path or EdsConfig, optional
        Overrides of ``data/eds.toml`` (a dict with the same structure), another
        settings file, or a loaded :class:`EdsConfig`. The key
        ``expert_knowledge`` (a path) selects another expert-knowledge file.
    load_exponent : float
        ``k`` of ``P ~ n^k`` for the speed correction factor (1 constant torque,
        3 propeller law); overrides the config when given explicitly.
    action_interval : float, optional
        Minimum time from the deviation onset to the first action and between
        actions [s] (default: the config's, 5 s).

    Attributes
    ----------
    correction_factors : dict[str, float]
        Per sensor the total multiplicative correction (absent = 1.0); the loop
        multiplies the measured value by it before the ECS receives it.
    imposed : dict[str, float]
        Actuator -> position the UDS imposes now (``"waste_gate_valve"`` -> % open).
    reference : dict[str, float]
        The last DD expected values.
    detections, corrections, messages : list of dict
        ``dict(time, signal, classification, deviation, ...)``,
        ``dict(time, signal, factor, ...)``, ``dict(time, severity, text)``.
    """

    def __init__(self, model: ReferenceModel, config=None, *, load_exponent: float | None = None,
                 action_interval: float | None = None) -> None:
        self.model = model
        self._pred_key: tuple | None = None
        self._cond_key: tuple | None = None  # the last cycle's raw conditions and their (load, mode)
        self._cond_load_mode = (_NAN, 0)
        self._pred: tuple = ({}, {})
        ek_path = None
        if isinstance(config, EdsConfig):
            cfg = config
        elif config is None or isinstance(config, Mapping):
            over = dict(config or {})
            ek_path = over.pop("expert_knowledge", None)
            cfg = load_eds_config(over)
        else:
            cfg = load_eds_config(path=config)
        self.config = cfg
        self.knowledge: ExpertKnowledge = load_expert_knowledge(ek_path, cfg.inactive)
        self.load_exponent = float(load_exponent) if load_exponent is not None else cfg.load_exponent
        if not (math.isfinite(self.load_exponent) and self.load_exponent > 0):
            raise ValueError(f"load_exponent = {load_exponent!r} must be a positive number")
        self.action_interval = float(action_interval) if action_interval is not None else cfg.action_interval
        if not (math.isfinite(self.action_interval) and self.action_interval >= 0):
            raise ValueError(f"action_interval = {action_interval!r} must be a number >= 0")

        self.correction_factors: dict[str, float] = {}
        self.imposed: dict[str, float] = {}
        self.reference: dict[str, float] = {}
        self.detections: list[dict] = []
        self.corrections: list[dict] = []
        self.messages: list[dict] = []
        #: The loop's check of an engine speed CF against the independent pickups
        #: (:class:`dftwin.eds.speed_cf_check.SpeedCFCheck`; None: no pickups) and the failure it found.
        self.speed_cf_check = None
        self.speed_vote_failure: dict | None = None
        #: Correction factors withdrawn (the fault went away): ``dict(time, signal, factor, reason)``.
        self.withdrawals: list[dict] = []
        self._cf_info: dict[str, dict] = {}        # sensor -> time the factor in force was set, its records
        self._cf_hist: dict[str, list[float]] = {}  # sensor -> its last 4 readings (step re-check)
        self._err_hist: dict[str, list[tuple[float, float]]] = {}  # sensor -> (time, raw reading error) per CF

        # ------------------------------------------------ parameter axis and precomputed arrays
        extra = [n for n in ("engine_speed", *cfg.steady_keys) if n not in MONITORED]
        self.names: tuple[str, ...] = tuple(MONITORED) + tuple(dict.fromkeys(extra))
        self.index = {n: i for i, n in enumerate(self.names)}
        n = len(self.names)
        self._monitored = np.array([nm in MONITORED for nm in self.names])
        self._mode_active = {m: self._monitored & ~np.isin(np.array(self.names), list(cfg.inactive.get(m, ())))
                             for m in MODE_NAMES}
        self._floor = np.array([cfg.floor.get(nm, cfg.default_floor) for nm in self.names])
        self._normal = np.array([cfg.zone_overrides.get(nm, (cfg.normal, cfg.warning))[0] for nm in self.names])
        self._warning = np.array([cfg.zone_overrides.get(nm, (cfg.normal, cfg.warning))[1] for nm in self.names])
        self._key_idx = np.array([self.index[k] for k in cfg.steady_keys], dtype=int)
        self._mon_names = [nm for nm in self.names if nm in MONITORED]

        cyc = cfg.cycle
        self._ma = RingBuffer(max(1, round(cfg.average_window / cyc)), n, float, 0.0)
        k = max(1, round(cfg.steady_window / cyc))
        self._lev = ZoneRing(k, n)
        self._win = RingBuffer(k, n, float, 0.0)   # raw readings over the steady window (CF estimates)
        spreads = [cfg.steady_spread_overrides.get(key, cfg.steady_spread) for key in cfg.steady_keys]
        # optional [steady] spread_window [s]: the spread test over a shorter stretch than the judgement window
        # (the log path: a 1 s grid needs a 30-sample judgement window, the engine's steadiness is judged over
        # the online window's time scale); default: the steady window
        ks = max(1, min(k, round(float(cfg.raw.get("steady", {}).get("spread_window", cfg.steady_window)) / cyc)))
        # optional [steady] settle_window [s]: the settling tests (RD of the first vs the last third) over the
        # last stretch of the window only (the log path: the online window's time span); default: the window
        self._settle_cycles = max(1, min(k, round(float(cfg.raw.get("steady", {}).get("settle_window",
                                                                                    cfg.steady_window)) / cyc)))
        self._steady = SteadyDetector(ks, spreads, cfg.load_tolerance, cfg.steady_keys,
                                      [cfg.steady_scale.get(key, 0.0) for key in cfg.steady_keys])
        self._rdbuf = RingBuffer(k, n, float, np.nan)  # RD over the steady window (settling test)
        # the reference's measured error covariance in the scavenge-onset band (eds/low_load.py)
        self._onsets = load_onset_covariances(cfg.raw, model, cfg.where)
        self._fail = SensorFailureDetector(self.names, cfg)
        #: (parameter index, actuator) of the position feedbacks (eds.toml [failure] position_feedback)
        self._position_idx = [(self.index[p], a) for p, a in
                              cfg.raw.get("failure", {}).get("position_feedback", {}).items() if p in self.index]
        self._act = ActuatorMonitor(cfg)
        lg = cfg.raw.get("lag", {})
        pairs = [(self.index[a], self.index[b], a, b) for a, b in lg.get("pairs", {}).items()
                 if a in self.index and b in self.index]
        self._lag = LagMonitor(pairs, cfg.cycle, float(lg.get("window", 30.0)), float(lg.get("max_lag", 5.0)),
                               float(lg.get("min_lag", 0.5)), float(lg.get("max_ratio", 0.7)),
                               float(lg.get("min_change", 0.03)), float(lg.get("interval", 0.0)),
                               float(lg.get("min_fit", 0.8)), float(lg.get("min_motion", 0.01)))
        self._delay_reported: set[str] = set()
        self._delay_pending: dict[str, tuple] = {}

        # ------------------------------------------------ competing hypotheses (docs/eds.md)
        raw = cfg.raw if "hypotheses" in cfg.raw else {**load_eds_config().raw, **cfg.raw}
        self.hcfg = load_hypothesis_config(raw if "hypotheses" in raw else load_eds_config().raw, cfg.where)
        self._evidence = EvidenceTrend(self.hcfg.evidence_span, self.hcfg.evidence_z)
        #: the EWG test's follow check of the boost reading against the turbocharger speed (eds/ewg_follow.py)
        self._ewg_follow = load_boost_follow_check(raw, cfg.where)
        #: the confirmation of a single-sensor fault while the engine settles (eds/settling.py)
        self._settle_confirm = load_settling_confirmation(raw, cfg.where)
        self._ewg_follow_idx = (self.index.get("charge_air_pressure"), self.index.get("turbocharger_speed"))
        self._sigsets, _ = load_shipped(list(self.names))
        from ..uds.simulation import CALCULATED

        self._noise_abs = np.array([self.hcfg.noise.get(nm, 0.0) for nm in self.names])
        self._noise_src = np.arange(n)
        self._noise_gain = np.ones(n)
        for nm, (sensor, expo) in CALCULATED.items():
            if nm in self.index and sensor in self.index:
                self._noise_src[self.index[nm]] = self.index[sensor]
                self._noise_gain[self.index[nm]] = expo
        self._model_sigma_tab = {
            m: np.fmax(np.array([self.hcfg.model_sigma.get(m, {}).get(nm, self.hcfg.model_sigma_floor) for nm in self.names]),
                       self.hcfg.model_sigma_floor) for m in ("diesel", "gas")}
        self._candidates = {m: {e.sensor for e in self.knowledge.for_mode(m)} | {"engine_speed"} for m in MODE_NAMES}
        self._band_cache: tuple | None = None
        self._hyp_cache: tuple | None = None  # (key, (active names, hypotheses, pairs)) of _residuals
        self._cond_last: Mapping | None = None
        self.health = HealthTracker()  #: estimated health index per component (eds/health.py)
        self._det_since: float | None = None
        self._winner: str | None = None
        self._winner_since = -math.inf
        self._quiet_since = -math.inf
        self._status_failed: set[str] = set()
        self._imposed_quiet: float | None = None
        self._noisy: set[str] = set()
        self._cycles = 0
        self._last_load = math.nan
        self._load_change_t = math.nan
        self._fail_reported: dict[str, tuple[str, float]] = {}
        fr = cfg.raw.get("failure", {})
        #: A failure of the same sensor within this time of the last one is the same episode [s].
        self.failure_repeat_hold = float(fr.get("repeat_hold", 30.0))
        #: Excess noise: variance test of the second differences against the class noise (eds/noise_check.py).
        self._noise_test = noise_test_from_config(self.names, self._noise_abs * self._fail.sensor, cfg)
        #: ``[failure.noise] enabled`` (default true): the offline log path turns the test off on a grid
        #: coarser than the cycle its process allowance was measured at (dftwin.logs.diagnose).
        self._noise_enabled = bool(fr.get("noise", {}).get("enabled", True))
        fo = fr.get("follow", {})
        #: A sensor about to be corrected must have followed the last load change of at least
        #: ``load_change`` [% MCR] by ``ratio`` of what its reference moved, when that was at least
        #: ``min_change`` (relative): otherwise it is frozen with noise on top, a failure (never a CF).
        self.follow_load_change = float(fo.get("load_change", 5.0))
        self.follow_min_change = float(fo.get("min_change", 0.01))
        self.follow_ratio = float(fo.get("ratio", 0.25))
        #: Steady levels seen: [(mode, load [%], window mean readings, reference)], the newest last.
        self._levels: list[tuple[int, float, np.ndarray, np.ndarray]] = []
        #: The last hypothesis decision (for displays and tests).
        self.last_decision = None
        self._drift_init()  # corrected sensors watched for a drift (eds/drift_correction.py)

        # ------------------------------------------------ state
        self._ep = _Episode()
        #: Region 1 of the statechart (eds/state.py): may the EDS judge this cycle.
        self.judgement = StateMachine("judgement", Judgement.TRANSIENT, JUDGEMENT_TRANSITIONS)
        #: Region 2: where the diagnosis of the fault episode stands.
        self.episode = StateMachine("episode", Episode.WATCHING, EPISODE_TRANSITIONS)
        self._ewg_sensor: str | None = None  # the sensor the EWG test (Episode.EWG_TEST) is for
        self._last_action = -math.inf
        self._skip_rate = False  # set by an action: the next cycle skips the rate-of-change check
        self._extrapolated = False
        self._reported = np.zeros(n, np.int8)
        self._reported_zero = self._reported  # (an array of reported zones known to be all normal: never written to)
        self._internal_error = False
        self._t = math.nan
        self._mode = 0
        nanv = np.full(n, np.nan)
        self._ref, self._ma_val, self._ec, self._rd = nanv, nanv.copy(), nanv.copy(), nanv.copy()
        self._active = np.zeros(n, bool)
        self._nans = [_NAN] * n
        self._getter = operator.itemgetter(*self.names) if n > 1 else None  # (_array's fast path)
        self._sd = None
        self._bands = None
        self._checkable_cache: dict = {}
        self._base_active_key: tuple | None = None
        self._first_demand: float | None = None
        self._base_active = np.zeros(n, bool)
        self._level = np.zeros(n, np.int8)
        self._zero_level = np.zeros(n, np.int8)
        self._all_true, self._all_false = np.ones(n, bool).tobytes(), np.zeros(n, bool).tobytes()

    # ================================================================== public
    def update(self, t: float, readings: Mapping[str, float], conditions: Mapping[str, float],
               actuators: Mapping[str, tuple[float, float]] = {}) -> list[dict]:
        """One EDS cycle; returns the events of this cycle (see the module text).

        Never raises on bad values: NaN, missing, infinite or out-of-range
        readings are classified; unusable conditions suspend judgement.
        """
        events: list[dict] = []
        try:
            self._update_quiet(float(t), readings, conditions, actuators or {}, events)
        except Exception as exc:  # a bug must not stop the engine's loop: report it once, suspend
            if not self._internal_error:
                self._internal_error = True
                self._emit(events, float(t) if isinstance(t, (int, float)) else _NAN, "EDS", "internal_error", None,
                           "alarm", f"EDS internal error, judgement suspended: {type(exc).__name__}: {exc}", message=True)
        return events

    def set_sensor_status(self, signal: str, status: str, kind: str | None = None, t: float | None = None) -> None:
        """Tell the EDS that the loop's own validation switched a control sensor.

        Parameters
        ----------
        signal : str
            The sensor (e.g. ``"engine_speed"``).
        status : {"ok", "failed"}
            ``"failed"``: the ECS runs on a substitute; the EDS excludes the sensor from the
            diagnosis, removes any correction factor on it and records one sensor_failure
            detection (unless it already has one this episode). ``"ok"``: back in the diagnosis.
        kind : str, optional
            The failure kind the validation found (``frozen``, ``out_of_range``, ...).
        t : float, optional
            Engine time [s] (default: the EDS's last cycle).
        """
        if status not in ("ok", "failed"):
            raise ValueError(f"status = {status!r}: allowed 'ok' or 'failed'")
        tt = self._t if t is None else float(t)
        if status == "failed":
            if signal in self._status_failed:
                return
            self._status_failed.add(signal)
            self._drop_cf(tt, signal, f"{kind or 'failure'} reported by the control-sensor validation")
            if signal in self.index and self._fail.failed[self.index[signal]]:
                return  # the EDS's own check already reported it
            if not any(d["signal"] == signal and d["classification"] == "sensor_failure" and d.get("episode") == id(self._ep)
                       for d in self.detections[-20:]):
                self.detections.append({"time": tt, "signal": signal, "classification": "sensor_failure",
                                        "kind": kind or "failed", "source": "control-sensor validation",
                                        "episode": id(self._ep)})
                self.messages.append({"time": tt, "severity": "alarm",
                                      "text": f"{self._label(signal)}: failed ({kind or 'reported by the ECS'}); the ECS runs "
                                              f"on a substitute; excluded from the diagnosis; {self.knowledge.maintenance(signal)}"})
        else:
            self._status_failed.discard(signal)

    def _drop_cf(self, t: float, signal: str, why: str) -> None:
        """A sensor that fails loses its correction factor (a CF on a failed reading is never right)."""
        if signal in self.correction_factors:
            old = self.correction_factors.pop(signal)
            self._ep.corrected.pop(signal, None)
            self._corrections_removed(t, signal)
            for rec in self._cf_info.get(signal, {}).get("records", ()):
                rec.setdefault("removed", t)  # summary.json corrections: when and why the factor went
                rec.setdefault("removed_reason", why)
            self._forget_cf(signal)
            self.messages.append({"time": t, "severity": "warning",
                                  "text": f"{self._label(signal)}: correction factor {old:.4f} removed ({why})"})
        if self._ewg_sensor == signal and EWG in self.imposed:
            self.imposed.pop(EWG, None)
            self._end_ewg_test(t, "ewg_sensor_failed")

    def _corrections_removed(self, t: float, signal: str) -> None:
        """Episode CORRECTED -> DIAGNOSING when the last factor of the episode is gone."""
        if self.episode.state is Episode.CORRECTED and not self._ep.corrected:
            self.episode.fire("corrections_removed", t, sensor=signal)

    def _end_ewg_test(self, t: float, trigger: str) -> None:
        """Episode EWG_TEST -> CORRECTED or DIAGNOSING (guard: factors of this episode in force)."""
        self.episode.fire(trigger, t, guard="with_corrections" if self._ep.corrected else "without_corrections",
                          sensor=self._ewg_sensor)
        self._ewg_sensor = None

    @property
    def steady(self) -> bool:
        """True when the EDS judged the last cycle steady."""
        return self.judgement.state is Judgement.STEADY

    def status(self) -> dict:
        """Snapshot of the monitoring (for displays and tests; not used by the loop)."""
        out = {}
        for i, nm in enumerate(self.names):
            if not self._monitored[i]:
                continue
            f = int(self._fail.failed[i])
            zone = "failed" if f else (ZONE_NAMES[int(self._level[i])] if self._active[i] else "excluded")
            out[nm] = {"expected": float(self._ref[i]), "actual": float(self._ma_val[i]), "ec": float(self._ec[i]),
                       "rd": float(self._rd[i]), "zone": zone, "failure": FAILURE_KINDS[f]}
        return {"time": self._t, "steady": self.steady,
                "state": "imposing" if self.episode.state is Episode.EWG_TEST else "monitoring",
                "judgement": self.judgement.state.value, "episode": self.episode.state.value, "parameters": out,
                "imposed": dict(self.imposed), "correction_factors": dict(self.correction_factors),
                "onset": self._ep.onset, "extrapolated": self._extrapolated}

    # ================================================================== events
    def _emit(self, events, t, source, kind, signal, severity, text, *, message=False, **extra) -> None:
        ev = {"time": t, "source": source, "kind": kind, "signal": signal, "severity": severity, "message": text}
        ev.update(extra)
        events.append(ev)
        if message:
            self.messages.append({"time": t, "severity": severity, "text": text})

    def _label(self, sensor: str) -> str:
        return self.knowledge.label(sensor)

    @property
    def _active(self) -> np.ndarray:
        """The parameters judged this cycle: in the mode, above their floor, finite EC, not failed or excluded."""
        a = self._active_val
        if a is None:  # (the cycle found nothing failed or excluded: base & finite EC, formed on the first read)
            base, ec = self._active_src
            a = self._active_val = base & np.isfinite(ec)
        return a

    @_active.setter
    def _active(self, value: np.ndarray) -> None:
        self._active_val = value

    # ================================================================== one cycle
    def _update(self, t: float, readings, conditions, actuators, events) -> None:
        if not math.isfinite(t):
            return
        self._t = t
        cfg = self.config
        names = self.names
        # ------------------------------------------------ conditions and reference
        try:
            ckey = tuple(map(conditions.get, _CONDITION_KEYS))
        except Exception:  # noqa: BLE001 - no usable mapping: the general path below says why
            ckey = None
        if ckey is not None and ckey == self._cond_key:  # the same conditions as the last cycle: the same load, mode
            load, mode = self._cond_load_mode
        else:
            try:
                load = _num(conditions.get("load"))
                mode_f = _num(conditions.get("mode"))
            except AttributeError:
                load = mode_f = _NAN
            mode = int(round(mode_f)) if math.isfinite(mode_f) and int(round(mode_f)) in MODE_NAMES else 0
            self._cond_key, self._cond_load_mode = ckey, (load, mode)
        ref_ok = False
        vals: Mapping = {}
        std: Mapping = {}
        if mode and math.isfinite(load):
            try:
                # the DD prediction is a pure function of the 7 conditions: at constant conditions
                # (the steady state the EDS judges) the last one is reused, exactly
                key = ckey if ckey is not None else tuple(map(conditions.get, _CONDITION_KEYS))
                if key == self._pred_key:
                    vals, std = self._pred
                    reused = True
                else:
                    vals, std = self.model.predict_one(conditions)
                    self._pred_key, self._pred = key, (vals, std)
                    reused = False
                ref_ok = type(vals) is dict or isinstance(vals, Mapping)
            except Exception as exc:  # the model refuses these conditions: no judgement
                reason = f"{type(exc).__name__}: {exc}"
            else:
                reason = "the model returned no values"
        else:
            reason = "operating conditions unusable (load or mode missing or not finite)"
        had_ref = self.judgement.state is not Judgement.NO_REFERENCE  # the last cycle's
        if ref_ok and reused and had_ref:
            # the same prediction as the last cycle (steady conditions): its arrays and bands are reused
            self._cond_last = conditions
            ref, sd = self._ref, self._sd
        elif ref_ok:
            self._cond_last = conditions
            ref = _array(vals, names, self._nans)
            sd = _array(std, names, self._nans) if cfg.std_factor > 0.0 and isinstance(std, Mapping) and std else None
            self._sd = sd
            self._bands = None
            self._base_active_key = None
            self.reference = dict(vals)
            self._extrapolated = _num(vals.get("extrapolated", 0.0)) > 0.5
            if not had_ref:
                self._emit(events, t, "EDS", "reference", None, "info", "DD reference available again: monitoring resumed")
        else:
            ref = np.full(len(names), np.nan)
            sd = None
            self._sd = None
            self._bands = None
            self._base_active_key = None
            self._pred_key = None
            if had_ref:
                self._emit(events, t, "EDS", "reference", None, "warning",
                           f"no DD reference ({reason}): judgement suspended", message=True)
        self._ref = ref
        mode_key = mode or self._mode or 1
        if mode:
            self._mode = mode
        mode_active = self._mode_active[mode_key]

        # ------------------------------------------------ readings, failures
        v = _array(readings, names, self._nans, self._getter)
        fin = np.isfinite(v)
        code = None
        if fin.tobytes() != self._all_true:  # (a bytes comparison: a fraction of count_nonzero's cost)
            code = np.zeros(len(names), np.int8)
            for i in np.flatnonzero(~fin):
                code[i] = MISSING if not isinstance(readings, Mapping) or names[i] not in readings else NAN
            v = np.where(fin, v, np.nan)  # inf -> NaN (classified, then ignored)
        if self.correction_factors:
            self._step_recheck(t, v, events)
            if self.speed_cf_check is not None and "engine_speed" in self.correction_factors:
                recheck_held_speed_cf(self, t, events)  # the ratio to the pickups' vote must stay steady
        if self._drift.tracks:
            self._drift_step(t, events)
        skip = self._skip_rate or (mode != 0 and self._steady.mode not in (None, mode))  # a mode transfer steps the ECS outputs
        if math.isfinite(load) and not abs(load - self._last_load) <= cfg.load_tolerance:
            if math.isfinite(self._last_load):
                self._load_change_t = t
            self._last_load = load
        checkable = mode_active
        if actuators and self._position_idx:
            ck = (mode_key, tuple(actuators))
            got = self._checkable_cache.get(ck)
            if got is None:
                fed = [i for i, a in self._position_idx if a in actuators]
                got = mode_active.copy()
                got[fed] = False  # a held actuator is judged by command vs position, not as frozen
                self._checkable_cache[ck] = got
            checkable = got
        changed = self._fail.update(t, v, code, ref, checkable, skip_rate=skip, demand_since=self._load_change_t)
        self._skip_rate = False
        if changed.size:
            self._failure_events(t, changed, v, ref, events)
        for name, faulty, err in self._act.update(t, actuators, self.imposed):
            self._actuator_event(t, name, faulty, err, events)
        if self._lag.pairs:
            for got in self._lag.update(t, v, self._load_change_t):
                self._lag_event(t, *got, events)

        # ------------------------------------------------ steady state, moving average, EC / RD / zones
        if self.episode.state is Episode.EWG_TEST and self._steady.mode is not None and (
                mode != self._steady.mode or not abs(load - self._steady.load) <= cfg.load_tolerance):
            self._release(t, events, f"{'mode' if mode != self._steady.mode else 'load'} changed while imposing: "
                                     "EWG controller re-activated, boost pressure check abandoned", "ewg_demand_changed")
        ma = self._ma.push_mean(v)
        self._steady.update(t, load, mode, ma[self._key_idx])
        if self._first_demand is None:
            self._first_demand = self._steady.demand_since
        if self._steady.restarted:
            self._lev.reset()
            self._win.reset()
            self._rdbuf.reset()
        self._win.push(v)
        self._noise_test.at(MODE_NAMES.get(mode_key), load)  # the healthy noise of this load (eds/noise_check.py)
        self._noise_test.push(v)
        self._cycles += 1
        if self._noise_enabled and self._cycles % 10 == 0:
            self._noise_check(t, events)
        diff = ma - ref
        # EC = |diff / (0.5 (ref + ma))| (|a| / |b| == |a / b| exactly in IEEE arithmetic) and RD = diff / ref
        # (two plain divisions: cheaper than one broadcast over a (2, n) denominator)
        ec = ref + ma
        ec *= 0.5
        np.divide(diff, ec, out=ec)
        np.abs(ec, out=ec)
        rd = diff / ref
        bk = mode_key
        if self._base_active_key != bk:  # parameters judged here (mode, floor): fixed while the reference is
            self._base_active = mode_active & (np.abs(ref) > self._floor)
            self._base_active_key = bk
        if self._fail._any_failed or self._status_failed or self._noisy:
            active = self._base_active & np.isfinite(ec)
            if self._fail._any_failed:
                active &= self._fail.failed == 0
            if self._status_failed or self._noisy:
                active &= ~self._excluded_mask()
        else:  # nothing failed or excluded: base & finite EC, formed when read (the _active property)
            active = None
        if sd is None:
            normal, warning = self._normal, self._warning
        elif self._bands is not None:
            normal, warning = self._bands
        else:
            normal = np.fmax(self._normal, (cfg.std_factor * sd) / np.abs(ref))
            warning = np.fmax(self._warning, normal)
            self._bands = (normal, warning)
        over = ec > normal
        if over.tobytes() != self._all_false:
            if active is None:
                active = self._base_active & np.isfinite(ec)
            level = over.view(np.int8) + (ec > warning).view(np.int8)
            signed = np.where(rd < 0, -level, level)
            signed *= active
            n_dev = np.count_nonzero(signed)
        else:  # every parameter within its normal band (the healthy steady engine): nothing to sign
            level = signed = self._zero_level  # (never written to: the ring buffer copies it)
            n_dev = 0
        self._lev.push_row(signed, n_dev > 0)
        self._rdbuf.push(rd)
        self._ma_val, self._ec, self._rd, self._active_val, self._level = ma, ec, rd, active, level
        self._active_src = (self._base_active, ec)
        if self.episode.state is Episode.EWG_TEST and self._ewg_follow is not None and self._ewg_follow_idx[1] is not None:
            self._ewg_follow.update(t, float(ma[self._ewg_follow_idx[0]]), float(ma[self._ewg_follow_idx[1]]))

        ep = self._ep
        if self._steady.restarted and self.episode.state is Episode.DIAGNOSING:
            ep.onset = None  # a demand change re-arms the episode clock
            self.episode.fire("demand_changed", t)
        if (self.episode.state is Episode.WATCHING and ref_ok and n_dev
                and t - self._steady.demand_since >= cfg.steady_window - _EPS):
            ep.onset = t
            self.episode.fire("deviation_onset", t)
        if ep.onset == t and self.judgement.state is Judgement.STEADY:  # a deviation appears while steady
            devs = [f"{names[i]} {_pct(rd[i])}" for i in np.flatnonzero(signed)]
            self._emit(events, t, "EDS", "deviation", None, "info",
                       "deviation from the DD reference at steady state: " + ", ".join(devs) + ": diagnosis started")

        # ------------------------------------------------ transient / steady
        steady = self._steady.steady and ref_ok and self._lev.count >= self._lev.size  # (the zone window full)
        was = self.judgement.state
        target = judgement_target(ref_ok, steady)
        if target is not was:
            if steady:
                self._emit(events, t, "EDS", "steady", None, "info", "steady state: judgement active")
            elif was is Judgement.STEADY:
                self._emit(events, t, "EDS", "transient", None, "info",
                           f"transient ({self._steady.reason if ref_ok else 'no reference'}): judgement suspended")
            self.judgement.fire(judgement_trigger(was, target), t, guard=None if ref_ok else "no_reference")
        if steady:
            if self._cycles % 10 == 0:
                self._remember_level(mode)
            self._judge(t, events)

    #: :meth:`_update` under ``np.errstate(all="ignore")``: NaN / inf readings are expected and classified
    #: (errstate as a decorator: the error state set per call, thread-safe, without building the context
    #: manager each cycle: about 1 us less than a ``with`` block; a subclass overriding ``_update`` wraps it again)
    _update_quiet = np.errstate(all="ignore")(_update)

    # ================================================================== judgement at steady state
    def _judge(self, t: float, events) -> None:
        if self._delay_pending:
            self._delay_confirm(t, events)
        if (self.episode.state is not Episode.EWG_TEST and not self._lev.nonzero_rows
                and (self._reported is self._reported_zero or not np.count_nonzero(self._reported))):
            # every active parameter normal over the whole window (the healthy fast path)
            self._det_since = None
            self._winner = None
            if self._drift.tracks:
                self._drift.confirm(t)  # the corrected readings agree with their reference: a drift line holds
            if self.episode.state is not Episode.WATCHING:
                self._end_episode(t, events)
            return
        names = self.names
        d = self._lev.data
        mn = d.min(axis=0)
        mx = d.max(axis=0)
        active = self._active
        pz = np.where(active, np.where(mn > 0, mn, np.where(mx < 0, mx, 0)), 0)
        # reported zones with a window of hysteresis both ways
        maxabs = np.where(active, np.maximum(np.abs(mn), np.abs(mx)), 0)
        rep = np.where(np.abs(pz) > self._reported, np.abs(pz), np.where(maxabs < self._reported, maxabs, self._reported))
        ch = np.flatnonzero(rep != self._reported)
        if ch.size:
            for i in ch:
                z = int(rep[i])
                sev = ("info", "warning", "alarm")[z]
                self._emit(events, t, "EDS", "zone", names[i], sev,
                           f"{names[i]}: {ZONE_NAMES[z]} zone (RD {_pct(self._rd[i])}, EC {self._ec[i] * 100:.1f} %)",
                           zone=ZONE_NAMES[z], deviation=float(self._rd[i]))
            self._reported = rep.astype(np.int8)
            if not np.count_nonzero(self._reported):
                self._reported_zero = self._reported
        if self.episode.state is Episode.EWG_TEST:
            self._imposing_step(t, events)
            return
        if np.count_nonzero(pz) and not self._settled(pz):  # deviations still decaying: the engine is settling
            return
        self._hypothesis_step(t, events)

    # ================================================================== hypotheses
    def _residuals(self, set_key: str):
        """Residuals, covariance factors and the hypotheses of ``set_key`` on the active parameters.

        Returns None when fewer than two parameters are active or the reference is missing."""
        hc = self.hcfg
        act = np.flatnonzero(self._active & self._monitored)
        if act.size < 2:
            return None
        ref = self._ref[act]
        wm = self._win.mean()[act]
        r = wm / ref - 1.0
        if not np.all(np.isfinite(r)):
            return None
        nwin = max(1, self._win.data.shape[0])
        # (a) sensor noise of the window mean, through the calculated parameters (full matrix)
        d = self._win.data
        p = self._win.pos
        order = np.concatenate((d[p:], d[:p]))
        online = _robust_noise(order)
        sig_abs = np.fmax(self._noise_abs, np.where(np.isfinite(online), online, 0.0))
        src = self._noise_src[act]
        gain = self._noise_gain[act]
        with np.errstate(all="ignore"):
            rel_src = sig_abs[src] / np.abs(self._ref[src]) / math.sqrt(nwin)
        rel_src = np.where(np.isfinite(rel_src), rel_src, 0.0)
        g = gain * rel_src
        same = src[:, None] == src[None, :]
        cov_noise = np.where(same, g[:, None] * g[None, :], 0.0)
        # (b) the reference's own error here
        # the hypotheses on the active axis (and its names) change only with the set, the operating point,
        # the active parameters and the sensors excluded: kept between the cycles of an episode
        skip = self._ep.excluded | self._failed_sensors() | self._status_failed
        hkey = (set_key, float(self._steady.load), self._pred_key, self._active.tobytes(), frozenset(skip),
                self._mode or 1, id(self._sigsets))
        cached = self._hyp_cache
        if cached is not None and cached[0] == hkey:
            act_names, hyps, pairs = cached[1]
        else:
            act_names, hyps, pairs = [self.names[i] for i in act], *self._hypotheses_on(set_key, act, skip)
            self._hyp_cache = (hkey, (act_names, hyps, pairs))
        ms = self._model_sigma(set_key)[act]
        ms, cov_onset = onset_terms(self._onsets, 1 if set_key == "diesel" else 2, float(self._steady.load),
                                    act_names, ms, hc.model_sigma_floor)
        # (c) unsettled operation: change of the window RD from its first to its last third
        # from the raw readings, less what their noise alone moves the two thirds' means (3 sigma)
        short = self._settle_cycles < order.shape[0]  # [steady] settle_window (the log path)
        so = order[-self._settle_cycles:] if short else order
        m = max(1, so.shape[0] // 3)
        with np.errstate(all="ignore"):
            drift = np.abs(so[-m:, act].mean(axis=0) - so[:m, act].mean(axis=0)) / np.abs(ref)
            drift_noise = 3.0 * (sig_abs[src] * math.sqrt(2.0 / m)) / np.abs(self._ref[src]) * np.abs(gain)
        drift = np.fmax(drift - np.where(np.isfinite(drift_noise), drift_noise, 0.0), 0.0)
        if short:
            # the rate is judged over the online time span, but a window must not straddle a step (a fault onset):
            # what a straight line does not explain over the whole window, beyond the noise (2 x the RMS
            # residual: about half a step anywhere in the window; 0 for a steady drift)
            y = order[:, act]
            xx = np.arange(y.shape[0], dtype=float) - 0.5 * (y.shape[0] - 1)
            with np.errstate(all="ignore"):
                slope = (xx @ (y - y.mean(axis=0))) / float(xx @ xx)
                res = y - y.mean(axis=0) - np.outer(xx, slope)
                excess = np.fmax(res.var(axis=0) - (sig_abs[src] * np.abs(gain) * np.abs(ref / self._ref[src])) ** 2, 0.0)
                step = 2.0 * np.sqrt(excess) / np.abs(ref)
            drift = np.fmax(drift, np.where(np.isfinite(step), step, 0.0))
        uns = hc.unsettled_factor * np.where(np.isfinite(drift), drift, 0.0)
        cov = cov_noise + np.diag(ms**2 + uns**2)
        cov_ref = cov_noise + np.diag((hc.kappa * ms) ** 2 + uns**2)
        if cov_onset is not None:
            cov = cov + cov_onset
            cov_ref = cov_ref + hc.kappa**2 * cov_onset
        try:
            chol = np.linalg.cholesky(cov)
            chol_ref = np.linalg.cholesky(cov_ref)
        except np.linalg.LinAlgError:
            return None
        logdet = 2.0 * float(np.sum(np.log(np.diag(chol_ref))) - np.sum(np.log(np.diag(chol))))
        return act, r, chol, (chol_ref, logdet), hyps, pairs

    def _hypotheses_on(self, set_key: str, act: np.ndarray, skip: set[str]) -> tuple[list, list]:
        """The hypotheses and simulated pairs of ``set_key`` at the current operating point on the axis ``act``."""
        hyps = []
        candidates = self._candidates.get(self._mode or 1, set())
        for sset in self._sigsets.get(set_key, ()):
            for h, (sizes, rd) in zip(sset.hypotheses, sset.at(float(self._steady.load), self._cond_last)):
                if h.kind == "sensor":
                    if h.target in skip or h.target not in candidates:
                        continue
                    if h.target in self.index and h.target != "engine_speed" and not self._active[self.index[h.target]]:
                        continue
                hyps.append((h.name, h.kind, (h.target,), sizes, rd[:, act]))
        pairs = []
        for sset in self._sigsets.get(set_key, ()):
            for name, targets, sa, sb, g in sset.pairs_at(float(self._steady.load)):
                if not any(t in skip for t in targets):
                    pairs.append((name, targets, sa, sb, g[:, :, act]))
        return hyps, pairs

    def _model_sigma(self, set_key: str) -> np.ndarray:
        """1-sigma relative error of the reference per parameter at the current conditions."""
        band = None
        fn = getattr(self.model, "error_band", None)
        if callable(fn) and self._cond_last is not None:
            key = self._pred_key
            if self._band_cache is not None and self._band_cache[0] == key:
                return self._band_cache[1]
            try:
                b = fn(self._cond_last)
                band = np.array([float(b.get(nm, math.nan)) for nm in self.names])
            except Exception:  # noqa: BLE001 - a model without a usable band: the data file's
                band = None
            if band is not None:
                band = np.fmax(np.where(np.isfinite(band), band, self._model_sigma_tab[set_key.split("_")[0]]),
                               self.hcfg.model_sigma_floor)
                self._band_cache = (key, band)
                return band
        return self._model_sigma_tab[set_key.split("_")[0]]

    def _decide(self, set_key: str, full: bool = True):
        got = self._residuals(set_key)
        if got is None:
            return None, None
        act, r, chol, ref, hyps, pairs = got
        val = getattr(self, "_sig_valid", None)  # a background degradation validated here (hypotheses.signature_validated)
        validated = dict([val[1]]) if val is not None and val[0] == (self._steady.demand_since, set_key) else None
        return decide(r, chol, hyps, self.hcfg.priors, self.hcfg, reference=ref, full=full, pairs=pairs,
                      mode=set_key, corrected=tuple(self.correction_factors),
                      params=tuple(self.names[i] for i in act), validated=validated), act

    def _hypothesis_step(self, t: float, events) -> None:
        """Detection, isolation and action from the competing hypotheses (docs/eds.md)."""
        hc = self.hcfg
        ep = self._ep
        mode_name = MODE_NAMES.get(self._mode or 1, "diesel")
        since = t - self._steady.demand_since
        # (the start of the EDS on a running engine is not a load change)
        settling = (since < hc.settle_after_load_change.get(mode_name, 0.0) - _EPS
                    and self.episode.state is not Episode.CORRECTED and self._steady.demand_since != self._first_demand)
        dec, act = self._decide(mode_name)
        if dec is None:
            return
        self.last_decision = dec
        if settling and not self._settling_conclusive(t, dec):
            # a deviation while the slow loops still settle (the EWG, the turbocharger and the exhaust
            # temperatures creep for tens of seconds after the end of a load ramp): only one sensor whose
            # fitted error holds still counts; anything else waits, silently, for the settled engine
            # (no 'unexplained' warning, no fallback rule, no multi-sensor fit on a moving pattern)
            self._det_since = None
            self._winner = None
            return
        if not dec.detected:
            # not significant: no judgement (the episode ends when every parameter is back in its
            # normal band over a whole window, the confirmation of the paper)
            self._det_since = None
            self._winner = None
            self._drift.confirm(t)
            return
        if self._det_since is None:
            self._det_since = t
        self._evidence.observe(t, dec.j_healthy)
        key = (self._steady.demand_since, mode_name)
        old = getattr(self, "_sig_valid", None)
        v = signature_validated(dec, hc, old[1] if old is not None and old[0] == key else None)
        if v is not None and not self._evidence.growing(t, self._det_since):
            # one degradation alone explains the settled residuals at this demand: its signature's mismatch
            # here is measured (docs/eds.md "A sensor fault beside a degradation"), a later sensor fault
            # cannot hide in its signature error
            self._sig_valid = (key, v)
        best = dec.best
        for f in (best, getattr(dec, "background", None)):  # the estimated health index (eds/health.py)
            if f is not None and f.kind == "degradation" and f.theta and dec.consistent:
                self.health.observe(t, f.targets[0], float(f.theta[0]), float(f.sigma[0]))
        bg = getattr(dec, "background", None)  # a degradation fitted together with the sensor fault(s)
        degraded = bool(bg is not None and bg.theta and bg.theta[0] >= self._min_degradation(bg.targets[0]))
        if (best is not None and best.kind in ("sensor", "sensors") and best.theta
                and max(abs(x) for x in best.theta) < hc.min_size and degraded and dec.isolated):
            # a degradation beside a sensor remainder below the reportable size (the error left by a factor
            # in force): the verdict is the degradation's; the sensor part is not news
            best = bg
        elif (best is not None and best.kind in ("sensor", "sensors") and best.theta
                and max(abs(x) for x in best.theta) < hc.min_size):
            # statistically significant but inside the paper's normal band (the 'sensor error region'
            # of DD model vs engine): not a fault worth an operator's attention; no detection, no CF
            self._det_since = None
            self._winner = None
            return
        if (best is not None and best.kind == "degradation" and best.theta
                and best.theta[0] < self._min_degradation(best.targets[0])):
            # a degradation too small to be worth an inspection (eds.toml min_degradation_fraction)
            self._det_since = None
            self._winner = None
            return
        name = None
        if dec.isolated and best is not None:
            # the persistent identity is what the EDS would act on: the degradation, or the most
            # upstream sensor of the winning set (a noise-level extra member may come and go)
            name = best.name if best.kind == "degradation" else self._upstream(best.targets)
        if name != self._winner:  # the winner's clock runs with the detection's (both must hold)
            self._winner, self._winner_since = name, t
        if t - self._det_since < hc.persistence - _EPS:
            return
        if self.episode.state is Episode.WATCHING:
            ep.onset = t
            self.episode.fire("detection_persisted", t)
        if name is None:
            if dec.consistent and (self._evidence.growing(t, self._det_since)
                                   or (ep.mechanical and best is not None and best.kind == "degradation")):
                # one explanation fits and the fault still grows (the evidence is accumulating), or the
                # degradation is reported already and only which part is in doubt: nothing new to warn
                return
            self._not_isolated(t, dec, act, events)
            return
        if t - self._winner_since < hc.persistence - _EPS:
            return
        if best.kind == "degradation":
            self._mechanical(t, best, dec, events)
            return
        if degraded:
            self._mechanical(t, bg, dec, events)
        sensors = [s for s in best.targets]
        # act on the most upstream sensor of the winning set first (an upstream error moves every
        # downstream loop: the paper corrects the speed before the boost)
        pick = sensors.index(self._upstream(best.targets))
        if sensors[pick] in self.correction_factors and self._recheck_fit(t, sensors[pick], best.theta[pick],
                                                                          best.sigma[pick], events):
            return  # the corrected reading is off by its own factor: the fault is gone, the factor withdrawn
        if sensors[pick] in self.correction_factors and not self._drift_settled(t):
            # a corrected sensor off right after a load change: the reference's own transient error as much
            # as the sensor's; no update, no drift verdict until the engine has settled (settle_after_load_change)
            return
        for s, th, sg in zip(best.targets, best.theta, best.sigma):
            if s not in ep.announced_set:
                ep.announced_set.add(s)
                ep.announced = s
                if self._drift.off_again(s, th, self.correction_factors.get(s)):
                    continue  # off again the way it was corrected for: the update decides drift or not (one alarm per cause)
                self._announce_h(t, s, th, sg, dec, events)
        if degraded:  # under a degradation no sensor gets a correction factor (its size rests on the signature)
            for s in sensors:
                why = (f"{self._label(s)}: off beside a degraded {bg.targets[0].replace('_', ' ')}: no correction "
                       f"factor while the engine is degraded; check the transmitter at the maintenance")
                if why not in ep.notices:
                    ep.notices.add(why)
                    self._emit(events, t, "UDS", "notice", s, "warning", why, message=True)
            return
        effects = {e.sensor: e for e in self.knowledge.for_mode(self._mode or 1)}
        eff = effects.get(sensors[pick])
        if getattr(dec, "equivalent", {}).get(sensors[pick]) and (eff is None or eff.correction != "none"):
            return  # a structurally equivalent explanation exists (hypotheses._dominated): the size is not its own
        self._act_on(t, sensors[pick], best.theta[pick], best.sigma[pick], eff, events)

    def _settling_conclusive(self, t: float, dec) -> bool:
        """While the engine settles: True when one single-sensor hypothesis wins and its fitted error holds still.

        A sensor bias gives a constant error; a settling engine a decaying pattern, which a sensor (or a
        set of sensors) may fit for a moment. The winner's size must agree, within
        max(settle_theta_fraction x |theta|, 3 sigma), with its isolated fit ``settle_confirm`` s earlier
        in the same settling period, the evidence pointing at it in between (eds/settling.py,
        eds.toml [settling])."""
        return self._settle_confirm.observe(t, self._steady.demand_since, dec)

    def _upstream(self, targets) -> str:
        """The sensor of ``targets`` feeding the most upstream controller (governor, EWG, GVU, none)."""
        order = {c: i for i, c in enumerate(self.config.controller_order)}
        effects = {e.sensor: e for e in self.knowledge.for_mode(self._mode or 1)}
        return min(targets, key=lambda s: (order.get(effects[s].controller, 99) if s in effects else 99,
                                           list(targets).index(s)))

    def _not_isolated(self, t: float, dec, act, events) -> None:
        """A persistent deviation no single explanation wins: warn and advise once, no CF."""
        ep = self._ep
        cfg = self.config
        names = self.names
        rd = {names[i]: float(self._rd[i]) for i in act}
        signs = {p: int(np.sign(v)) if abs(v) >= self._normal[self.index[p]] else 0 for p, v in rd.items()}
        if not ep.mechanical and is_mechanical(signs, rd, cfg):  # the paper's rule, kept as the fallback
            ep.mechanical = True
            med = float(np.median(list(rd.values())))
            self.detections.append({"time": t, "signal": "engine", "classification": "mechanical_failure",
                                    "deviation": med, "parameters": sorted(rd), "component": "unknown",
                                    "severity": math.nan, "rule": "paper: all parameters >= 5 %"})
            self._emit(events, t, "EDS", "mechanical_failure", "engine", "alarm",
                       f"all {len(rd)} active monitored parameters deviate by 5 % or more (median RD {_pct(med)}): "
                       "engine mechanical failure likely; no sensor correction; inspect the engine", message=True,
                       classification="mechanical_failure", component="unknown")
            return
        if ep.unexplained_sent:
            return
        b = dec.best
        if b is not None and b.theta and dec.consistent and max(abs(x) for x in b.theta) < self.hcfg.min_size:
            return  # the best explanation is below the reportable size: nothing to warn about
        ep.unexplained_sent = True
        best = dec.best
        why = ("the reference model is uncertain at this operating point" if best is not None and best.kind == "reference"
               else "no single explanation clearly better than the others" if dec.consistent
               else "no hypothesis explains the pattern within the noise")
        top = ", ".join(f"{f.name} {_pct(f.theta[0]) if f.theta else ''} (J {f.cost:.0f})" for f in dec.fits[:3])
        devs = ", ".join(f"{p} {_pct(v)}" for p, v in sorted(rd.items(), key=lambda kv: -abs(kv[1]))[:5])
        self._emit(events, t, "EDS", "unexplained", None, "warning",
                   f"persistent deviation from the DD reference ({devs}; J {dec.j_healthy:.0f} > {dec.threshold:.0f}): "
                   f"{why} (best: {top}; margin {dec.margin:.1f} < {self.hcfg.margin:g}): no correction; "
                   "check the sensors and the engine", message=True,
                   hypotheses=[f.as_dict() for f in dec.fits[:5]])

    def _min_degradation(self, component: str) -> float:
        """Smallest degradation severity of ``component`` the EDS alarms [-] (eds.toml, degradations.toml)."""
        frac = float(self.config.raw.get("hypotheses", {}).get("min_degradation_fraction", 0.0))
        if frac <= 0.0:
            return 0.0
        from ..faults.degradation import component_info

        try:
            return frac * float(component_info(component)["reference_severity"])
        except KeyError:
            return 0.0

    def _mechanical(self, t: float, best, dec, events) -> None:
        ep = self._ep
        if ep.mechanical:
            return
        ep.mechanical = True
        comp = best.targets[0]
        sev = float(best.theta[0])
        self.health.alarmed(t, comp)
        advice = self.knowledge.component_advice(comp)
        self.detections.append({"time": t, "signal": "engine", "classification": "mechanical_failure",
                                "deviation": sev, "component": comp, "severity": sev,
                                "severity_sigma": float(best.sigma[0]), "hypotheses": [f.as_dict() for f in dec.fits[:5]]})
        self._emit(events, t, "EDS", "mechanical_failure", "engine", "alarm",
                   f"engine degradation: {comp.replace('_', ' ')} (estimated severity {sev * 100:.1f} % "
                   f"+- {best.sigma[0] * 100:.1f} %): no sensor correction; maintenance: {advice}", message=True,
                   classification="mechanical_failure", component=comp, estimated_severity=sev)

    def _announce_h(self, t: float, sensor: str, theta: float, sigma: float, dec, events) -> None:
        label = self._label(sensor)
        eff = next((e for e in self.knowledge.for_mode(self._mode or 1) if e.sensor == sensor), None)
        key = eff.key if eff is not None and eff.key in self.index else sensor
        dev = float(self._rd[self.index[key]]) if key in self.index else theta
        if not math.isfinite(dev):
            dev = theta
        text = (f"{label} suspected: reading {_pct(theta)} +- {sigma * 100:.2f} % "
                f"({'high' if theta > 0 else 'low'}; best of the hypotheses: {dec.best.name}, cost {dec.best.cost:.1f}, "
                f"margin {dec.margin:.1f})")
        self.detections.append({"time": t, "signal": sensor, "classification": "sensor_abnormality",
                                "deviation": dev, "key_parameter": key, "estimated_error": theta,
                                "estimated_error_sigma": sigma,
                                "hypotheses": [f.as_dict() for f in dec.fits[:5]]})
        self._emit(events, t, "EDS", "detection", sensor, "warning", text, message=True,
                   classification="sensor_abnormality", deviation=dev)

    def _act_on(self, t: float, sensor: str, theta: float, sigma: float, effect, events) -> None:
        """Correction factor (or the EWG test) for a sensor-bias winner."""
        hc = self.hcfg
        correction = effect.correction if effect is not None else "direct"
        if correction == "none":
            note = f"advice:{sensor}"
            if note not in self._ep.notices:
                self._ep.notices.add(note)
                self._emit(events, t, "UDS", "notice", sensor, "warning",
                           f"{self._label(sensor)}: no automatic correction for this sensor; "
                           f"{self.knowledge.maintenance(sensor)}", message=True)
            return
        if self._blocked(t, sensor, events):
            return
        if correction == "impose_ewg" and self._mode == 2:
            target = float(self._ref[self.index["waste_gate_opening"]])
            if not math.isfinite(target):
                return
            self.imposed[EWG] = target
            self.episode.fire("ewg_imposed", t, sensor=sensor)
            self._ewg_sensor = sensor
            self._imposed_quiet = None
            ip, itc = self._ewg_follow_idx
            if self._ewg_follow is not None and ip is not None and itc is not None:
                self._ewg_follow.start(float(self._ma_val[ip]), float(self._ma_val[itc]))
            self._ep.actions[sensor] = self._ep.actions.get(sensor, 0) + 1
            self._emit(events, t, "UDS", "ewg_imposed", EWG, "info",
                       f"EWG driven to its reference opening {target:.1f} % to reveal the {self._label(sensor)} error",
                       message=True, position=target)
            self._after_action(t)
            return
        if abs(theta) < hc.cf_min_z * sigma or sigma > hc.cf_max_sigma:
            return  # the size is not known well enough for a factor yet
        self._apply(t, sensor, 1.0 / (1.0 + theta), events, sigma=sigma / (1.0 + theta) ** 2)

    # ------------------------------------------------------------------ a factor in force is re-checked
    def _step_recheck(self, t: float, v: np.ndarray, events) -> None:
        """Withdraw a correction factor whose sensor's fault ended with a step (an intermittent fault).

        The corrected reading of a sensor whose fault disappears jumps by ``CF - 1`` (relative)
        from one cycle to the next; a physical change of the engine ramps every reading and never
        steps one while it is still before and after (eds.toml [correction] withdraw_step_*)."""
        cfg = self.config
        for s in list(self.correction_factors):
            i = self.index.get(s)
            info = self._cf_info.get(s)
            if i is None or info is None:
                continue
            h = self._cf_hist.setdefault(s, [])
            h.append(float(v[i]))
            if len(h) > 4:
                del h[0]
            if len(h) < 4 or t - info["time"] < self.action_interval - _EPS:
                continue  # the factor itself is still being ramped in by the loop
            x0, x1, x2, x3 = h
            if not (x0 > 0.0 and x1 > 0.0 and x2 > 0.0 and x3 > 0.0):
                continue  # (also NaN)
            e = self.correction_factors[s] - 1.0
            d = x2 / x1 - 1.0
            quiet = max(abs(x1 / x0 - 1.0), abs(x3 / x2 - 1.0))
            floor = max(cfg.withdraw_step_min_z * math.sqrt(2.0) * self._noise_abs[i] / x1, float(self._normal[i]))
            if (e * d > 0.0 and abs(d - e) <= cfg.withdraw_step_tolerance * abs(e) and abs(d) >= floor
                    and quiet <= cfg.withdraw_step_quiet * abs(d)):
                self._withdraw(t, s, f"its corrected reading stepped by {_pct(d)} in one cycle, the size of the factor "
                                     f"({_pct(e)}): the sensor reads true again", events)

    def _recheck_fit(self, t: float, sensor: str, theta: float, sigma: float, events) -> bool:
        """At steady state: True (and the factor withdrawn) when the corrected reading is off by its own factor."""
        e = self.correction_factors[sensor] - 1.0
        tol = max(self.config.withdraw_fit_tolerance * abs(e), 3.0 * sigma)
        if theta * e > 0.0 and abs(theta - e) <= tol and abs(e) > 3.0 * sigma:
            self._withdraw(t, sensor, f"its corrected reading is off by {_pct(theta)} +- {sigma * 100:.2f} % against the "
                                      f"reference, the size of the factor ({_pct(e)}): the sensor reads true again", events)
            return True
        return False

    def _withdraw(self, t: float, sensor: str, why: str, events) -> None:
        """Remove the factor in force on ``sensor`` (its fault went away) and log it."""
        old = self.correction_factors.pop(sensor, None)
        if old is None:
            return
        self._ep.corrected.pop(sensor, None)
        self._corrections_removed(t, sensor)
        for rec in self._cf_info.get(sensor, {}).get("records", ()):
            rec.setdefault("withdrawn", t)
        self._forget_cf(sensor)
        self._drift.forget(sensor)
        self.withdrawals.append({"time": t, "signal": sensor, "factor": old, "reason": why})
        if self._ewg_sensor == sensor and EWG in self.imposed:
            self._release(t, events, f"{self._label(sensor)}: correction withdrawn: EWG controller re-activated",
                          "ewg_cf_withdrawn")
        self._emit(events, t, "UDS", "correction_withdrawn", sensor, "warning",
                   f"correction factor {old:.4f} of the {self._label(sensor)} withdrawn: {why}; an intermittent fault: "
                   f"check its wiring and connector; {self.knowledge.maintenance(sensor)}", message=True, factor=old)
        self._after_action(t)

    def _forget_cf(self, sensor: str) -> None:
        self._cf_info.pop(sensor, None)
        self._cf_hist.pop(sensor, None)
        self._err_hist.pop(sensor, None)

    def _imposing_step(self, t: float, events) -> None:
        """Paper U-2 (b)-(c): with the EWG held at its reference the boost reading reveals its error.

        Judged by the same hypothesis test as everything else, with the signatures of the
        open boost loop (``gas_ewg_imposed``)."""
        if t < self._last_action + self.action_interval - _EPS:
            return
        sensor = self._ewg_sensor or "charge_air_pressure"
        label = self._label(sensor)
        if self._act.faulty or self._act.since:
            bad = ", ".join(sorted(set(self._act.faulty) | set(self._act.since)))
            self._release(t, events, f"actuator not following its command ({bad}) while imposing: "
                                     "EWG controller re-activated, boost pressure check abandoned", "ewg_actuator_fault")
            self._ep.excluded.add(sensor)
            self._after_action(t)
            return
        follow = self._ewg_follow
        if follow is not None and follow.verdict in ("late", "inconsistent"):
            self._ewg_late(t, sensor, events)
            return
        if follow is not None and follow.pending:
            return  # the turbocharger moved: first see whether the boost reading moves with it
        dec, _ = self._decide("gas_ewg_imposed")
        if dec is None:
            return
        if dec.detected:
            self._imposed_quiet = None
        best = dec.best
        if dec.isolated and best is not None and sensor in best.targets:
            if not self._key_stable(self.index[sensor]):  # the turbocharger still moving to the imposed opening
                return
            k = best.targets.index(sensor)
            th, sg = best.theta[k], best.sigma[k]
            if abs(th) < self.hcfg.cf_min_z * sg or sg > self.hcfg.cf_max_sigma:
                return
            self._release(t, events, f"{label} reads {_pct(th)} +- {sg * 100:.2f} % at the reference EWG opening: "
                                     "EWG controller re-activated", "ewg_conclusive")
            if not self._apply(t, sensor, 1.0 / (1.0 + th), events, note=" with the EWG controller re-activated",
                               sigma=sg / (1.0 + th) ** 2):
                self._after_action(t)
        elif not dec.detected:
            # "reads correctly" only once the engine has settled at the imposed opening: nothing
            # significant for a whole settled window after the turbocharger lag
            if self._imposed_quiet is None:
                self._imposed_quiet = t
            if t - self._imposed_quiet < 2.0 * self.config.steady_window + self.hcfg.persistence - _EPS:
                return
            self._ep.excluded.add(sensor)
            self._release(t, events, f"{label} reads correctly at the reference EWG opening "
                                     f"(J {dec.j_healthy:.1f} <= {dec.threshold:.1f}): not faulty; EWG controller re-activated",
                          "ewg_reads_correctly")
            self._after_action(t)
        elif t - self._last_action > self._ewg_window():
            self._ep.excluded.add(sensor)
            self._release(t, events, f"{label}: the deviation at the reference EWG opening is not explained by the "
                                     "boost sensor alone: no correction; EWG controller re-activated", "ewg_not_explained")
            self._after_action(t)

    def _ewg_window(self) -> float:
        """How long the EWG test waits for a conclusive judgement [s].

        The ordinary window (persistence, two steady windows, one action interval); as long as the
        judgement after a gas load change when the follow check found the boost reading live: the
        EWG step moves the turbocharger and the exhaust temperatures as a load change does, and they
        creep for tens of seconds. Only then: a longer wait without the check let a boost reading
        delayed by 22 s catch up with the imposed opening and earn a wrong factor (C2027-0237;
        tests/test_ewg_test_delay.py)."""
        base = self.hcfg.persistence + 2.0 * self.config.steady_window + self.action_interval
        if self._ewg_follow is not None and self._ewg_follow.verdict == "follows":
            return max(base, self.hcfg.settle_after_load_change.get("gas", 0.0))
        return base

    def _ewg_late(self, t: float, sensor: str, events) -> None:
        """The boost reading did not follow the turbocharger at the imposed EWG opening: a late reading.

        Also when it moved against the turbocharger (verdict "inconsistent"): a live boost reading cannot
        oppose the compressor, so the reading shows an earlier state of the engine (a long delay in a
        loop that drifted: campaign seed 3001 C3001-0093, -0255: 27.5 s, a wrong factor 0.982 before), or
        the turbocharger speed reading is wrong; either way the evidence for a factor is not conclusive."""
        f = self._ewg_follow
        label = self._label(sensor)
        against = f.verdict == "inconsistent"
        self._ep.excluded.add(sensor)
        if sensor not in self._delay_reported and sensor not in self._failed_sensors():
            self._delay_reported.add(sensor)
            self.detections.append({"time": t, "signal": sensor, "classification": "sensor_abnormality", "kind": "delay",
                                    "deviation": _NAN, "witness_change": f.witness_change,
                                    "expected_change": f.expected_change, "reading_change": f.reading_change})
            self._emit(events, t, "EDS", "detection", sensor, "warning",
                       f"{label} reads late: at the imposed EWG opening the turbocharger speed moved "
                       f"{_pct(f.witness_change)}, which moves the boost {_pct(f.expected_change)}, but the reading "
                       f"moved {_pct(f.reading_change)} in {f.grace:g} s"
                       + (" (against the compressor: it shows an earlier state of the engine, or the turbocharger "
                          "speed reading is wrong)" if against else "")
                       + f": a slow transmitter (damping, impulse line) or signal delay; no correction (a delay is not "
                       f"a bias); {self.knowledge.maintenance(sensor)}",
                       message=True, classification="sensor_abnormality", failure="delay")
        self._release(t, events, f"{label} does not follow the engine at the reference EWG opening: no correction; "
                                 "EWG controller re-activated", "ewg_reading_late")
        self._after_action(t)

    def _rd_window(self) -> tuple[np.ndarray, int]:
        """RD buffer in time order (oldest first) and the length of a third of it."""
        d = self._rdbuf.data
        p = self._rdbuf.pos
        order = np.concatenate((d[p:], d[:p]))
        if self._settle_cycles < order.shape[0]:  # optional [steady] settle_window (the log path)
            order = order[-self._settle_cycles:]
        return order, max(1, order.shape[0] // 3)

    def _settled(self, pz: np.ndarray) -> bool:
        """True when the RD of every persistently deviating parameter is stable over the window."""
        order, m = self._rd_window()
        idx = np.flatnonzero(pz)
        a = order[:m, idx].mean(axis=0)
        b = order[-m:, idx].mean(axis=0)
        tol = np.fmax(self.config.settle_fraction * np.abs(b), self.config.settle_band * self._normal[idx])
        return bool(np.all(np.abs(b - a) <= tol))

    def _key_stable(self, i: int) -> bool:
        """True when the RD of key parameter ``i`` changed by at most ``cf_settle_band`` over the window.

        A correction factor is computed from the window mean of its key parameter; while that
        parameter still creeps (turbocharger lag after a previous correction) the factor would be
        off by the creep, so the UDS waits."""
        order, m = self._rd_window()
        a = float(order[:m, i].mean())
        b = float(order[-m:, i].mean())
        # sensor noise alone moves the two means: allow three standard errors of their difference
        y = order[:, i]
        if not np.all(np.isfinite(y)):
            return False
        x = np.arange(y.size, dtype=float)
        resid = y - np.polyval(np.polyfit(x, y, 1), x)  # a creep is a trend, noise is what is left
        noise = 3.0 * float(resid.std()) * math.sqrt(2.0 / m)
        return bool(math.isfinite(a) and math.isfinite(b) and abs(b - a) <= max(self.config.cf_settle_band, noise))

    def _failed_sensors(self) -> set[str]:
        f = np.flatnonzero(self._fail.failed)
        return {self.names[i] for i in f} | self._status_failed | self._noisy

    # ------------------------------------------------------------------ detection message
    def _window_mean(self, i: int) -> float:
        """Mean reading of parameter ``i`` over the steady window (less noise than the moving average)."""
        m = float(self._win.mean()[i])
        return m if math.isfinite(m) else float(self._ma_val[i])

    # ------------------------------------------------------------------ actions
    def _blocked(self, t: float, sensor: str, events) -> bool:
        """True (and a notice once) when no action may be taken now."""
        ep = self._ep
        onset = ep.onset if ep.onset is not None else t
        if t < max(onset, self._last_action) + self.action_interval - _EPS:
            return True
        why = None
        if self._act.faulty or self._act.since:
            bad = sorted(set(self._act.faulty) | set(self._act.since))
            why = f"actuator not following its command ({', '.join(bad)}): no sensor correction while it lasts"
        elif self._extrapolated and not self.config.act_when_extrapolated:
            why = "operating conditions outside the DD model's training range: no correction"
        elif ep.actions.get(sensor, 0) >= self.config.max_actions_per_sensor and not self._drift.drifting(sensor):
            why = (f"{self._label(sensor)}: {ep.actions[sensor]} corrections already this episode; no more: "
                   f"{self.knowledge.maintenance(sensor)}")
        if why is not None:
            if why not in ep.notices:
                ep.notices.add(why)
                self._emit(events, t, "UDS", "notice", sensor, "warning", why, message=True)
            return True
        return False

    def _remember_level(self, mode: int) -> None:
        """Keep this steady level's window mean readings and reference (one entry per level)."""
        load = float(self._steady.load)
        entry = (mode, load, self._win.mean().copy(), np.array(self._ref, dtype=float))
        lv = self._levels
        if lv and lv[-1][0] == mode and abs(lv[-1][1] - load) <= self.config.load_tolerance:
            lv[-1] = entry
        else:
            lv.append(entry)
            del lv[:-8]

    def _not_following(self, sensor: str) -> str | None:
        """Why ``sensor`` did not follow the last load change (a frozen reading with noise on top), or None.

        Compares the newest steady level with the latest earlier one of the same mode at least
        ``follow_load_change`` % MCR away: a reference that moved by ``follow_min_change`` or more
        while the reading moved less than ``follow_ratio`` of it, either way. A gain or offset fault follows
        (ratio ~ its gain), a frozen sensor does not (ratio ~ 0); a bias that started between the two levels
        may move the reading against its reference (ratio < 0), which a frozen reading cannot."""
        i = self.index.get(sensor)
        if i is None or len(self._levels) < 2:
            return None
        mode, load, read, ref = self._levels[-1]
        for m0, l0, r0, f0 in reversed(self._levels[:-1]):
            if m0 != mode or abs(l0 - load) < self.follow_load_change:
                continue
            d_ref, d_read = float(ref[i] - f0[i]), float(read[i] - r0[i])
            if not (math.isfinite(d_ref) and math.isfinite(d_read) and ref[i] != 0):
                return None
            if abs(d_ref) < self.follow_min_change * abs(float(ref[i])):
                return None
            ratio = d_read / d_ref
            # frozen: the reading stayed (|ratio| ~ 0); one that moved against its reference by more than
            # follow_ratio of it is not frozen (a bias that started between the two levels: C2028-0601, -0835)
            if abs(ratio) < self.follow_ratio:
                return (f"load {l0:.0f} -> {load:.0f} %: its reference moved {d_ref / float(f0[i]) * 100:+.1f} %, "
                        f"the reading {d_read / float(r0[i]) * 100:+.1f} %")
            return None
        return None

    def _apply(self, t: float, sensor: str, cf: float, events, note: str = "", sigma: float = math.nan) -> bool:
        ep = self._ep
        why_frozen = self._not_following(sensor)
        if why_frozen is not None:  # frozen with noise on top: a failure, never a correction factor
            if sensor not in ep.excluded:
                ep.excluded.add(sensor)
                self.detections.append({"time": t, "signal": sensor, "classification": "sensor_failure",
                                        "deviation": math.nan, "kind": "not_following", "value": math.nan})
                self._emit(events, t, "EDS", "sensor_failure", sensor, "alarm",
                           f"{self._label(sensor)}: sensor failure, the reading does not follow the engine "
                           f"({why_frozen}): frozen? no correction; excluded from the diagnosis; "
                           f"{self.knowledge.maintenance(sensor)}",
                           message=True, classification="sensor_failure", failure="not_following")
            return False
        if sensor == "engine_speed" and self.speed_cf_check is not None:
            cf = vet_speed_cf(self, t, cf, events=events, sigma=sigma)  # the independent pickups must agree
            if cf is None:
                return False
        total = self.correction_factors.get(sensor, 1.0) * cf
        if math.isfinite(cf) and not self._drift_before_update(t, sensor, cf, sigma, events):
            return False  # a drift past its limit: failed, never a correction factor
        if not (math.isfinite(cf) and abs(cf - 1.0) <= self.config.max_deviation
                and abs(total - 1.0) <= self.config.max_deviation):
            why = (f"{self._label(sensor)}: error too large for an automatic correction (CF {cf:.4g}): "
                   f"treat as a failure; {self.knowledge.maintenance(sensor)}")
            if why not in ep.notices:
                ep.notices.add(why)
                self._emit(events, t, "UDS", "notice", sensor, "alarm", why, message=True)
            ep.excluded.add(sensor)
            return False
        self.correction_factors[sensor] = total
        ep.corrected[sensor] = ep.corrected.get(sensor, 1.0) * cf
        self.episode.fire("correction_applied", t, sensor=sensor)
        ep.actions[sensor] = ep.actions.get(sensor, 0) + 1
        rec = {"time": t, "signal": sensor, "factor": cf, "total": total, "factor_sigma": sigma}
        self.corrections.append(rec)
        info = self._cf_info.setdefault(sensor, {"records": []})
        info["time"] = t
        info["records"].append(rec)
        self._cf_hist[sensor] = []
        self._err_hist.setdefault(sensor, []).append((t, 1.0 / total - 1.0))
        note += self._drift_after_update(t, sensor, rec, events)
        unc = f" +- {sigma:.4f}" if math.isfinite(sigma) else ""
        self._emit(events, t, "UDS", "correction", sensor, "info",
                   f"correction applied to the {self._label(sensor)}: CF {cf:.4f}{unc} (total {total:.4f}){note}",
                   message=True, factor=cf, factor_sigma=sigma)
        self._after_action(t)
        return True

    def _after_action(self, t: float) -> None:
        self._last_action = t
        self._skip_rate = True
        self._ma.reset()
        self._lev.reset()
        self._win.reset()
        self._rdbuf.reset()
        self._steady.restart("correction applied")
        self._ep.announced = None
        self._det_since = None
        self._winner = None

    def _release(self, t: float, events, text: str, trigger: str) -> None:
        """End the EWG test (``trigger``: which of its endings, eds/state.py) and hand the EWG back."""
        pos = self.imposed.pop(EWG, None)
        self._end_ewg_test(t, trigger)
        self._emit(events, t, "UDS", "ewg_released", EWG, "info", text, message=True,
                   position=pos if pos is not None else _NAN)

    def _end_episode(self, t: float, events) -> None:
        ep = self._ep
        if ep.corrected:
            cfs = ", ".join(f"{self._label(s)} CF {self.correction_factors.get(s, 1.0):.4f}" for s in ep.corrected)
            self._emit(events, t, "UDS", "confirmed", None, "info",
                       f"corrections confirmed: every active monitored parameter within its normal band ({cfs})",
                       message=True, sensors=sorted(ep.corrected))
            for s in ep.corrected:
                self._emit(events, t, "UDS", "maintenance", s, "warning",
                           f"maintenance: {self.knowledge.maintenance(s)}", message=True)
        elif ep.mechanical or ep.announced:
            self._emit(events, t, "EDS", "normal", None, "info", "every active monitored parameter back within its normal band",
                       message=True)
        self.episode.fire("confirmed" if self.episode.state is Episode.CORRECTED else "all_normal", t)
        self._ep = _Episode()

    # ------------------------------------------------------------------ failure events
    def _failure_events(self, t: float, changed: np.ndarray, v: np.ndarray, ref: np.ndarray, events) -> None:
        """Sensor failure state changes: one detection per sensor and kind per episode of failure.

        A calculated quantity (bmep, bsfc, lambda ...) is never a failed sensor: it is NaN
        because its source sensor failed, which is reported on the source. A sensor that fails
        loses its correction factor. A failure that clears and returns within
        ``failure_repeat_hold`` s is the same failure (no flood, no chattering)."""
        hold = self.failure_repeat_hold
        for i in changed:
            name = self.names[i]
            if not self._fail.sensor[i]:
                continue
            code = int(self._fail.failed[i])
            kind = FAILURE_KINDS[code]
            if code:
                self._drop_cf(t, name, f"sensor failure: {FAILURE_WORDS[code]}")
                last = self._fail_reported.get(name)
                if last is not None and t - last[1] < hold:
                    self._fail_reported[name] = (last[0], t)
                    continue
                self._fail_reported[name] = (kind, t)
                with np.errstate(all="ignore"):
                    dev = float((v[i] - ref[i]) / ref[i]) if math.isfinite(ref[i]) and ref[i] != 0 else _NAN
                rng = SIGNALS[name].range if name in SIGNALS else None
                extra = f" [{rng[0]:g}, {rng[1]:g}] {SIGNALS[name].unit}" if code == 3 and rng else ""
                self.detections.append({"time": t, "signal": name, "classification": "sensor_failure",
                                        "deviation": dev, "kind": kind, "value": float(v[i])})
                self._emit(events, t, "EDS", "sensor_failure", name, "alarm",
                           f"{name}: sensor failure, {FAILURE_WORDS[code]}{extra} (reading {v[i]:.6g}): "
                           f"excluded from the diagnosis; {self.knowledge.maintenance(name)}",
                           message=True, classification="sensor_failure", failure=kind)
            else:
                last = self._fail_reported.get(name)
                if last is not None:
                    self._fail_reported[name] = (last[0], t)
                self._emit(events, t, "EDS", "sensor_recovered", name, "info",
                           f"{name}: reading valid again: back in the diagnosis")

    def _excluded_mask(self) -> np.ndarray:
        """Parameters of sensors the loop declared failed or found noisy, with their calculated ones."""
        bad = self._status_failed | self._noisy
        idx = [self.index[b] for b in bad if b in self.index]
        m = np.zeros(len(self.names), bool)
        if idx:
            m[idx] = True
            m |= np.isin(self._noise_src, idx)
        return m

    def _noise_check(self, t: float, events) -> None:
        """Excess noise: the variance test of eds/noise_check.py beyond its stated false-alarm rate."""
        bad = self._noise_test.excess()
        sig = self._noise_test.sigma
        for i in bad:
            name = self.names[i]
            if name in self._status_failed or self._noise_test.consequence_of(name, self._noisy):
                continue
            last = self._fail_reported.get(name)
            if last is not None and t - last[1] < self.failure_repeat_hold:
                self._fail_reported[name] = (last[0], t)
                continue
            self._fail_reported[name] = ("noise", t)
            self._drop_cf(t, name, "excessive noise")
            self._noisy.add(name)
            self.detections.append({"time": t, "signal": name, "classification": "sensor_failure", "kind": "noise",
                                    "deviation": _NAN, "noise_sigma": float(sig[i]), "class_sigma": float(self._noise_abs[i])})
            self._emit(events, t, "EDS", "sensor_failure", name, "alarm",
                       f"{name}: sensor failure, excessive noise (std {sig[i]:.4g} {SIGNALS[name].unit if name in SIGNALS else ''}, "
                       f"{sig[i] / self._noise_abs[i]:.1f}x its transmitter class): excluded from the diagnosis; "
                       f"{self.knowledge.maintenance(name)}", message=True, classification="sensor_failure", failure="noise")

    def _lag_event(self, t: float, sensor: str, partner: str, tau: float, ratio: float, since: float, events) -> None:
        """A sensor found reading late on a load change: one detection per cause, no correction."""
        if not self._lag.significant(tau, ratio):
            self._delay_reported.discard(sensor)  # reads in time again: a later delay is a new cause
            return
        if sensor in self._delay_reported or sensor in self._failed_sensors():
            return
        t_from = since - self._lag.max_lag
        if self._last_action >= t_from or any(d["signal"] == sensor and d["time"] >= t_from for d in self.detections[-20:]):
            return  # the window holds a correction step or a detected fault of the sensor: its shape is not a delay
        # a delayed sensor reads right at steady state: reported at the next steady judgement that finds
        # its reading within its normal band (a bias that began during the change is the bias path's)
        old = self._delay_pending.get(sensor)
        if (old is not None and since in self._lag.between_changes and since - old[3] >= 0.5 * self._lag.window - 1e-9
                and abs(tau - old[0]) <= max(0.5, 0.2 * old[0])):
            # a second window between load changes, overlapping the first by at most half, finds the same lag:
            # the loop's own motion shows it (a step bias moves the reading once, it is not explained by a lag twice)
            del self._delay_pending[sensor]
            self._report_delay(t, sensor, partner, tau, ratio, since, events)
            return
        if old is not None and since in self._lag.between_changes:
            if since - old[3] < 0.5 * self._lag.window - 1e-9:
                return  # keep the first window until an independent one can confirm it
        self._delay_pending[sensor] = (tau, ratio, partner, since)

    def _delay_confirm(self, t: float, events) -> None:
        """At steady state: report a pending delay whose sensor reads normal, drop one that deviates."""
        for sensor in list(self._delay_pending):
            i = self.index[sensor]
            d = self._lev.data[:, i]
            if bool(np.all(d > 0)) or bool(np.all(d < 0)):
                del self._delay_pending[sensor]  # deviates persistently at steady state: a bias, not (only) a delay
                continue
            tau, ratio, partner, since = self._delay_pending.pop(sensor)
            self._report_delay(t, sensor, partner, tau, ratio, since, events)

    def _report_delay(self, t: float, sensor: str, partner: str, tau: float, ratio: float, since: float, events) -> None:
        self._delay_reported.add(sensor)
        self.detections.append({"time": t, "signal": sensor, "classification": "sensor_abnormality", "kind": "delay",
                                "deviation": _NAN, "delay": tau, "residual_ratio": ratio, "partner": partner})
        self._emit(events, t, "EDS", "detection", sensor, "warning",
                   f"{self._label(sensor)} reads late: it follows the {partner.replace('_', ' ')} {tau:.1f} s behind "
                   + (f"over {since:.0f}-{since + self._lag.window:.0f} s, its own loop moving the engine"
                      if since in self._lag.between_changes else f"on the load change at {since:.0f} s")
                   + f" (fit residual {ratio:.2f} of the unshifted one): a slow transmitter "
                   f"(damping, impulse line) or signal delay; no correction (a delay is not a bias); "
                   f"{self.knowledge.maintenance(sensor)}", message=True, classification="sensor_abnormality",
                   failure="delay", delay=tau)

    def _actuator_event(self, t: float, name: str, faulty: bool, err: float, events) -> None:
        if faulty:
            self.detections.append({"time": t, "signal": name, "classification": "actuator_fault",
                                    "deviation": err / 100.0, "error": err})
            self._emit(events, t, "EDS", "actuator_fault", name, "alarm",
                       f"{name.replace('_', ' ')} does not follow its command (position error {err:+.1f} % points): "
                       "actuator fault; sensor corrections suspended while it lasts", message=True,
                       classification="actuator_fault", deviation=err / 100.0)
        else:
            self._emit(events, t, "EDS", "actuator_recovered", name, "info",
                       f"{name.replace('_', ' ')} follows its command again", message=True)


def _robust_noise(order: np.ndarray) -> np.ndarray:
    """Per-sample noise std of each column, robust to steps and ramps.

    From the second differences ``x[k+1] - 2 x[k] + x[k-1]``: white noise of std s gives them a
    std of s sqrt 6, whose median absolute value is 0.6745 of that; a ramp (a load change) gives 0
    and a step (a fault onset, a correction) moves two of them only."""
    with np.errstate(all="ignore"):
        d2 = order[2:] - 2.0 * order[1:-1] + order[:-2]
        return np.median(np.abs(d2), axis=0) / (0.6745 * math.sqrt(6.0))


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError, OverflowError):
        return _NAN


def _array(d: Mapping, names, nans, getter=None) -> np.ndarray:
    """Values of ``names`` in ``d`` as a float array (NaN for missing or unusable).

    ``getter``: ``operator.itemgetter(*names)`` (two or more names), the fast path for a plain
    ``dict`` that holds every name (the same values; a missing one falls back to ``d.get``)."""
    if getter is not None and type(d) is dict:
        try:
            return np.fromiter(getter(d), float, len(names))
        except Exception:  # noqa: BLE001 - a name missing or a value unusable: the general path below
            pass
    try:
        return np.fromiter(map(d.get, names, nans), float, len(names))
    except AttributeError:
        return np.full(len(names), np.nan)
    except (TypeError, ValueError, OverflowError):
        return np.array([_num(d.get(n, _NAN)) for n in names], dtype=float)
