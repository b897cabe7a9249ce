"""The unified digital system (UDS) loop: plant, ECS, FOS, AMS, ESS and EDS joined.

One fixed control step ``dt`` (default 0.02 s)::

    true plant values ──► FOS sensor faults ──► measured
    measured x UDS correction factors ──► corrected (what the ECS receives)
    ECS (governor, EWG, GVU) ──► commands ──► UDS imposed positions, FOS actuator faults ──► plant
    AMS, ESS ◄── measured ;  EDS ◄── corrected (every EDS cycle, default 0.1 s)

The same loop runs a scenario file (``dftwin simulate``), the built-in case
studies (``dftwin case``) and the fault campaign.
"""

from __future__ import annotations

import os

import contextlib
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.actuator_watch import ActuatorWatch
from ..control.tables import load_ecs_config
from ..engine.spec import EngineSpec
from ..engines import EngineDataSet, resolve, using
from ..control.load_acceptance import FuelFaultLoadShare, LoadAcceptance
from ..control.protection_config import load_protection_config
from ..control.sensor_supervisor import ControlSensorSupervisor
from ..engine.plant import EWG, GVU, RACK
from ..faults.degradation import DegradationSchedule, health_columns
from ..faults.injector import FaultInjector
from ..safety.ams import AlarmMonitor
from ..safety.ess import GasSafety
from ..safety.gas_detection import GasLeakMonitor
from ..safety.limits import load_gas_detection_config
from ..safety.overspeed import OverspeedTrip
from ..scenario import Scenario
from ..signals import MODES, MONITORED, SENSORS
from ..twin import DEFAULT_DT
from .recorder import Recorder, base_summary, interrupt_reason, progress
from .warm_start import settled_twin

#: Calculated monitored parameters and how a sensor reading enters them:
#: value_view = value_true * (reading / true) ** exponent.
CALCULATED = {
    "lambda": ("charge_air_mass_flow", 1.0),
    "bmep": ("brake_power", 1.0),
    "brake_efficiency": ("brake_power", 1.0),
    "bsec": ("brake_power", -1.0),
    "bsfc": ("brake_power", -1.0),
    "nox": ("brake_power", -1.0),
    "co2": ("brake_power", -1.0),
}

#: Plant signals recorded beside the monitored parameters.
PLANT_COLUMNS = (
    "engine_speed", "engine_speed_setpoint", "charge_air_pressure_setpoint", "gas_manifold_pressure_setpoint",
    "pilot_fuel_mass_flow", "gas_mass_flow", "diesel_mass_flow", "exhaust_gas_mass_flow", "gvu_valve_position", "mode",
)

#: Loop columns: the load the scenario demands and the load the engine takes [% MCR], the independent
#: speed pickups [rpm] and the expected boost the ECS validates against [bar].
LOOP_COLUMNS = ("load_demanded", "load_applied", "backup_speed", "generator_speed", "charge_air_pressure_expected")


@dataclass
class RunResult:
    """What one run produced.

    Attributes
    ----------
    summary : dict
        The content of ``summary.json``.
    events : list of dict
        Every event, as in ``events.jsonl``.
    columns : tuple of str
        Time-series columns (after ``time``).
    data : ndarray, shape (rows, 1 + len(columns))
        The recorded time series, ``time`` first.
    out_dir : Path or None
        Where the files were written.
    wall_time : float
        Wall-clock seconds of the run loop.
    """

    summary: dict
    events: list
    columns: tuple
    data: np.ndarray
    out_dir: Path | None = None
    wall_time: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_pandas(self):
        """The time series as a DataFrame indexed by ``time`` [s]."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=("time", *self.columns)).set_index("time")


class _MemoryRecorder:
    """Recorder stand-in that keeps everything in memory (campaigns, tests)."""

    def __init__(self, columns, record_interval: float = 0.1) -> None:
        self.columns = tuple(columns)
        self._index = {c: i + 1 for i, c in enumerate(self.columns)}
        self.record_interval = record_interval
        self._rows: list[np.ndarray] = []
        self._next = 0.0
        self.events: list[dict] = []
        self.summary: dict = {}

    def due(self, t: float) -> bool:
        return t + 1e-9 >= self._next

    def record(self, t: float, values) -> None:
        row = np.full(len(self.columns) + 1, np.nan)
        row[0] = t
        idx = self._index
        for k, v in values.items():
            row[idx[k]] = v
        self._rows.append(row)
        self._next = t + self.record_interval

    def event(self, ev) -> dict:
        self.events.append(dict(ev))
        return ev

    @property
    def data(self) -> np.ndarray:
        return np.vstack(self._rows) if self._rows else np.empty((0, len(self.columns) + 1))

    def finish(self, summary=None) -> None:
        if summary is not None:
            self.summary = dict(summary)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> bool:
        return False


def imposition_changes(t: float, before: dict[str, float], now: dict[str, float]) -> list[dict]:
    """Log entries for the actuator impositions that changed between ``before`` and ``now`` at ``t`` [s]."""
    out = [{"time": t, "actuator": name, "position": pos, "state": "imposed"}
           for name, pos in now.items() if before.get(name) != pos]
    out += [{"time": t, "actuator": name, "position": None, "state": "released"} for name in before if name not in now]
    return out


def _columns(with_reference: bool) -> list[str]:
    cols = list(MONITORED) + [c for c in PLANT_COLUMNS if c not in MONITORED] + list(LOOP_COLUMNS)
    for s in SENSORS:
        cols += [f"{s}_measured", f"{s}_corrected"]
    if with_reference:
        cols += [f"{m}_reference" for m in MONITORED]
    return cols


class UnifiedDigitalSystem:
    """One engine's closed loop: twin + FOS + AMS + ESS (+ EDS when enabled).

    Parameters
    ----------
    scenario : Scenario
        What to run.
    model : object, optional
        The DD model (``predict_one``); needed when ``scenario.uds_enabled``.
        None with UDS enabled: the run goes on unopposed and says so once.
    eds_options : dict, optional
        Keyword arguments of :class:`dftwin.eds.EngineDiagnostics`
        (``action_interval`` ...).
    dt : float
        Control step [s].
    eds_period : float
        EDS cycle [s].
    cf_ramp : float
        Time over which a new correction factor is ramped in [s] (0: a step).
    engine : str, path or EngineDataSet, optional
        The engine (:mod:`dftwin.engines`: a shipped name or a data set folder; default the engine
        in force). Its engine, ECS, alarm, safety and protection data build the loop; the
        scenario's ``load_model``, else the data set's, is the shaft load.
    """

    def __init__(self, scenario: Scenario, model=None, eds_options: dict | None = None, dt: float = DEFAULT_DT,
                 eds_period: float = 0.1, cf_ramp: float = 2.0,
                 engine: str | Path | EngineDataSet | None = None) -> None:
        #: The engine data set the loop is built from (every data file of the run).
        self.engine = resolve(engine)
        with using(self.engine):
            self._build(scenario, model, eds_options, dt, eds_period, cf_ramp)

    def _build(self, scenario, model, eds_options, dt, eds_period, cf_ramp) -> None:
        eng = self.engine
        _check_cylinders(scenario)
        self.scenario = scenario
        self.dt = dt
        op = scenario.operating_point
        self.load_model = scenario.load_model or eng.load_model
        self.twin = settled_twin(op, dt=dt, spec=EngineSpec.load(eng.spec), ecs_config=load_ecs_config(eng.ecs),
                                 load_model=self.load_model)
        self.twin.time = 0.0
        self.fos = FaultInjector(list(scenario.faults), dt, seed=scenario.seed, sensor_dynamics=scenario.sensor_dynamics)
        #: Mechanical degradations of the scenario: they act on the plant physics, never on readings.
        self.degradation = DegradationSchedule(scenario.degradations)
        self.ams = AlarmMonitor(eng.alarms)
        pl = self.twin.plant
        # the ESS validates the gas manifold pressure transmitter against the GVU valve's flow law
        self.ess = GasSafety(eng.ess)
        self.ess.enable_validation(dt, (pl.gvu_coefficient, pl.t_gas), pl.v_gm * 1e5 / (pl.r_gas * pl.t_gas))
        #: Gas detection in the double-walled gas pipe ventilation and the GVU mass balance (data/ess.toml).
        self.gas_monitor = GasLeakMonitor(pl.v_gm * 1e5 / (pl.r_gas * pl.t_gas), load_gas_detection_config(eng.ess),
                                          seed=scenario.seed)
        self.eds = None
        self.notices: list[str] = []
        if scenario.uds_enabled:
            if model is None:
                self.notices.append("UDS enabled but no data-driven model given: faults act unopposed")
            else:
                from ..eds import EngineDiagnostics

                opts = dict(eds_options or {})
                if scenario.uds_action_interval is not None:
                    opts.setdefault("action_interval", scenario.uds_action_interval)
                opts.setdefault("load_exponent", 1.0 if self.twin.load_model == "constant_torque" else 3.0)
                self.eds = EngineDiagnostics(model, **opts)
        self.eds_period = eds_period
        self._next_eds = 0.0
        self._faulted_actuators = tuple(sorted({f.signal for f in scenario.faults if f.signal in
                                                ("fuel_rack", "gas_admission_valve", "waste_gate_valve", "gvu_valve")}))
        #: A new correction factor is ramped in over this time [s], so that the ECS sees no step.
        self.cf_ramp = cf_ramp
        self._cf_state: dict[str, tuple[float, float, float, float]] = {}
        #: A change of a factor in force by at most this (relative) acts at once, without the ramp: the
        #: EDS cycle's step of a factor following a drift (0.1 %/s x 0.1 s = 1e-4; 10x that margin).
        self.cf_follow_step = 1e-3
        self._drift_failures_seen = 0
        self._detections_seen = 0  # EDS detections looked at for late control sensors
        self._drift_substituted: list[str] = []  # monitoring sensors failed by their drift (DD reference stands in)
        self.mode_changes: list[dict] = []
        self.imposed_log: list[dict] = []
        self._imposed_last: dict[str, float] = {}
        self.alarms: list[dict] = []
        self.shutdown_time: float | None = None
        self.measured: dict[str, float] = {}
        self.corrected: dict[str, float] = {}
        self.views: dict[str, float] = {}
        # closed-loop protection (data/protection.toml): control-sensor validation, overspeed trip,
        # loading ramp, actuator watch
        prot = load_protection_config(eng.protection)
        self._prot = prot
        self.supervisor = ControlSensorSupervisor(dt, scenario.seed, self.twin.ecs.waste_gate.table, prot)
        if self.eds is not None:  # a speed CF must agree with the independent pickups (eds/speed_cf_check.py)
            from ..eds.speed_cf_check import SpeedCFCheck, load_speed_cf_config

            self.eds.speed_cf_check = SpeedCFCheck(load_speed_cf_config(), self.supervisor.pickups.agree)
        self.overspeed = OverspeedTrip(prot["overspeed_trip"])
        self.acceptance = LoadAcceptance(prot["load_acceptance"], scenario.load_at(0.0))
        pl = self.twin.plant
        self.actuator_watch = ActuatorWatch(prot["actuator_watch"], dt, time_constants={
            "fuel_rack": pl.tau_rack, "waste_gate_valve": pl.tau_ewg, "gvu_valve": pl.tau_gvu})
        self.load_demanded = scenario.load_at(0.0)
        self._fuel_share: FuelFaultLoadShare | None = None
        self.load_limits: list[dict] = []
        self._limited_since: float | None = None  # the governor on its fuel limiter with the speed low since [s]
        self._limiter_share = False  # the PMS load share carries the load (governor limiter-bound)
        self.loop_detections: list[dict] = []
        self._ramping = False
        self._hunting_warned = False
        self._ewg_test_seen = False  # the EDS imposes the EWG (its boost test): seen at the last validation
        self._boost_ewg_hold: float | tuple | None = None  # the EWG map (or held opening) of a failed boost
        self._rec = None

    # ------------------------------------------------------------------ one step
    def _conditions(self) -> dict[str, float]:
        op = self.scenario.operating_point
        gas = bool(self.twin.gas_mode[0])
        return {
            "load": float(self.twin.load[0]), "mode": float(MODES["gas" if gas else "diesel"]),
            "ambient_temperature": op.ambient_temperature,
            "air_cooler_coolant_temperature": op.air_cooler_coolant_temperature,
            "gvu_gas_pressure": op.gvu_gas_pressure, "diesel_lhv": op.diesel_lhv, "gas_lhv": op.gas_lhv,
        }

    def _actuator_hook(self, t, c):
        if self.eds is not None and "waste_gate_valve" in self.eds.imposed:
            self.twin.ecs.waste_gate.imposed = float(self.eds.imposed["waste_gate_valve"])
        elif ("charge_air_pressure" in self.supervisor.substitutes and bool(self.twin.gas_mode[0])
              and self.supervisor.boost_substitute_source != "turbocharger speed"):
            # no measured substitute: the EWG goes to its reference / held opening
            self.twin.ecs.waste_gate.imposed = self._ewg_fallback()
        else:
            self.twin.ecs.waste_gate.imposed = math.nan
        for name in self._faulted_actuators:
            xs = self.twin._xs
            if name == "fuel_rack":
                c.rack = self.fos.actuator(t, name, c.rack, xs[RACK])
            elif name == "gas_admission_valve":
                c.gas_duration = self.fos.actuator(t, name, c.gas_duration)
            elif name == "waste_gate_valve":
                c.waste_gate = self.fos.actuator(t, name, c.waste_gate, xs[EWG])
            elif name == "gvu_valve":
                c.gvu_valve = self.fos.actuator(t, name, c.gvu_valve, xs[GVU])
        return c

    def _ewg_fallback(self) -> float:
        """EWG opening [%] with a failed boost sensor (gas mode): the DD reference opening when the EDS
        runs, else the healthy engine's settled opening at the load it takes (the open-loop EWG map).

        Not the opening held at the failure: a reading that failed low (frozen, drifting) has driven the
        EWG shut before it was found, and a shut EWG raises the exhaust back pressure; the engine then
        needs more fuel than the air-fuel limiter allows at the substitute boost and stays slow. The map
        is the twin's own warm-start table (settled healthy engine over load, default conditions,
        :mod:`dftwin.uds.warm_start`), what an engine maker's ECS carries as the EWG feed-forward."""
        if self.eds is not None and self.eds.reference:
            ref = float(self.eds.reference.get("waste_gate_opening", math.nan))
            if math.isfinite(ref):
                return ref
        if self._boost_ewg_hold is None:
            from .warm_start import TABLE_LOADS, settled_table

            try:
                row = np.asarray(settled_table(self.twin)["gas"][EWG], dtype=float)
                self._boost_ewg_hold = (TABLE_LOADS, row) if np.all(np.isfinite(row)) else float(self.twin._xs[EWG])
            except Exception:  # noqa: BLE001 - no table: the opening held at the failure
                self._boost_ewg_hold = float(self.twin._xs[EWG])
        if isinstance(self._boost_ewg_hold, tuple):
            loads, row = self._boost_ewg_hold
            return float(np.interp(float(self.twin.load[0]), loads, row))
        return self._boost_ewg_hold

    def _transfer_to_diesel(self, t: float, reason: str, rec) -> None:
        tw = self.twin
        fuel_kw = float(tw.outputs["fuel_power"])
        p = tw.plant
        cyc_rate = p.cylinders * tw._xs[0] / 60.0 * p.cycles_per_rev
        rack = fuel_kw * 1e3 / (cyc_rate * p.rack_gain * tw.conditions.diesel_lhv[0] * 1e6)
        tw.gas_mode[0] = False
        tw.ecs.governor.pid[False].integral = min(max(rack / tw.ecs.governor.full_scale[0], 0.0), 1.0)
        change = {"time": t, "from": "gas", "to": "diesel", "reason": reason}
        self.mode_changes.append(change)
        rec.event({"time": t, "source": "ESS", "kind": "mode_change", "signal": "mode", "severity": "alarm",
                   "message": f"gas trip: transfer to diesel mode ({reason})"})

    def _factor(self, t: float, sensor: str, target: float) -> float:
        """Correction factor in force at ``t``: a new factor is ramped in over ``cf_ramp`` s (bumpless)."""
        st = self._cf_state.get(sensor)
        if st is None or st[1] != target:
            now = self._factor_now(t, st) if st is not None else 1.0
            # a factor following a drift line moves by a few 1e-5 per EDS cycle: no step for the ECS to be
            # spared, it acts at once (a ramp restarted every cycle would make it lag the drift)
            small = st is not None and abs(target / now - 1.0) <= self.cf_follow_step
            ramp = self.cf_ramp
            st = (target if small else now, target, t, ramp)
            self._cf_state[sensor] = st
        return self._factor_now(t, st)

    def _factor_now(self, t: float, st) -> float:
        f0, f1, t0, ramp = st
        if ramp <= 0.0:
            return f1
        a = min(max((t - t0) / ramp, 0.0), 1.0)
        return f0 + (f1 - f0) * a

    def _measure(self, t: float, out: dict) -> None:
        """True sensor values -> FOS -> measured (once per step), then the corrected view."""
        self.true = {s: out[s] for s in SENSORS}
        self.measured = self.fos.sensors(t, self.true)
        self._correct(t)

    def _correct(self, t: float) -> None:
        """What the ECS receives: measured x the correction factors in force at ``t``."""
        cf = self.eds.correction_factors if self.eds is not None else {}
        corrected = dict(self.measured)
        subs = self.supervisor.substitutes
        for s, f in cf.items():
            if s not in subs:
                corrected[s] = self.measured[s] * self._factor(t, s, f)
        # a failed control sensor: the ECS receives the substitute, whatever correction factor the EDS holds
        corrected.update(subs)
        if self._drift_substituted and self.eds is not None:
            # a monitoring sensor failed by its drift: its DD reference stands in (as the boost's does), never a CF
            ref = self.eds.reference
            for s in self._drift_substituted:
                v = float(ref.get(s, math.nan)) if ref else math.nan
                if math.isfinite(v):
                    corrected[s] = v
        self.corrected = corrected

    def _calculated(self, readings: dict, out: dict) -> dict:
        view = dict(readings)
        for name, (sensor, expo) in CALCULATED.items():
            tv = out[name]
            ts = self.true[sensor]
            r = readings.get(sensor, math.nan)
            ratio = r / ts if ts not in (0.0,) and math.isfinite(ts) else math.nan
            view[name] = tv * ratio**expo if ratio > 0 else math.nan
        return view

    # ------------------------------------------------------------------ per-step stages
    def _apply_load(self, t: float) -> None:
        """Demanded load -> the load the engine accepts (loading ramp), set on the twin."""
        tw = self.twin
        demand = self.scenario.load_at(t)
        gas = bool(tw.gas_mode[0])
        # the fuel actuator of the running mode does not follow its command (after a gas trip the diesel rack
        # carries the engine again)
        fuel_faulty = ("gas_admission_valve" if gas else "fuel_rack") in self._actuator_faulty()
        fuel_faulty = self._limiter_bound(t, fuel_faulty)
        if t == 0.0:
            applied = self.acceptance.applied
        elif fuel_faulty:
            # the governor has lost its authority: the PMS holds the frequency by the set's load share
            # (droop with frequency restoration, dftwin.control.load_acceptance.FuelFaultLoadShare)
            if self._fuel_share is None:
                self._fuel_share = FuelFaultLoadShare(self._prot["load_acceptance"], self.acceptance.applied)
            applied = self._fuel_share.update(self.supervisor.speed_vote, tw.ecs.governor.setpoint, self.dt, demand)
            self.acceptance.applied = applied
        else:
            applied = self.acceptance.update(demand, bool(tw.gas_mode[0]), self.dt)
        self.load_demanded = demand
        tw.load[0] = applied
        limited = abs(applied - demand) > 1e-9
        if limited and not self._ramping:
            self._ramping = True
            ev = {"time": t, "source": "ECS", "kind": "load_ramp", "signal": "load", "severity": "info",
                  "message": f"load demand {demand:.1f} % taken along the loading ramp from {applied:.1f} % "
                             f"(data/protection.toml [load_acceptance])", "demanded": demand, "applied": applied}
            self._emit(ev)
            self.load_limits.append({"time": t, "demanded": demand, "applied": applied})
        elif not limited:
            self._ramping = False

    def _limiter_bound(self, t: float, fuel_faulty: bool) -> bool:
        """Also hand the load to the PMS load share while the governor sits on its fuel limiter and the
        engine cannot hold its speed, in diesel mode (``protection.toml [load_acceptance] limiter_*``).

        The governor has then lost its authority as with a fuel actuator that does not follow: with the
        boost lost (an EWG stuck open after a transfer to diesel) the smoke limiter holds the fuel below
        what the load needs, the speed falls, the boost with it, and the set stalls (adversarial PF8-08:
        EWG held at 80 %, diesel 72 %: 514 -> 1 rpm in 15 s). The PMS takes load off the set instead
        (the droop load share of :class:`dftwin.control.load_acceptance.FuelFaultLoadShare`) and gives
        it back as the speed recovers; the share ends once it carries the whole demand again off the limiter.
        """
        cfg = self._prot["load_acceptance"]
        band = float(cfg.get("limiter_speed_band", 0.0))
        tw = self.twin
        if band <= 0.0 or (bool(tw.gas_mode[0]) and not self._limiter_share):
            # diesel mode only (the smoke limiter's mode): in gas mode the loading ramp and the ESS act,
            # and a droop share's load swing upsets the GVU (adversarial PF4-08: a frozen boost reading
            # on a gas load step made the GVU valve miss its command and tripped gas)
            self._limited_since = None
            return fuel_faulty
        vote = self.supervisor.speed_vote
        low = math.isfinite(vote) and vote < tw.ecs.governor.setpoint * (1.0 - band)
        # the limiter flag is worked out on request (governor.fuel_limited): only when it can matter
        limited = (low or self._limiter_share) and bool(np.asarray(tw.ecs.governor.fuel_limited).reshape(-1)[0])
        if limited and low:
            if self._limited_since is None:
                self._limited_since = t
        else:
            self._limited_since = None
        if self._limiter_share:
            share = self._fuel_share
            done = (share is None or share.applied >= self.scenario.load_at(t) - 1e-6) and not limited
            if done:
                self._limiter_share = False
                self._fuel_share = None if not fuel_faulty else self._fuel_share
            return True if not done else fuel_faulty
        if self._limited_since is not None and t - self._limited_since >= float(cfg["limiter_time"]) - 1e-9:
            self._limiter_share = True
            self._emit({"time": t, "source": "ECS", "kind": "load_reduction", "signal": "load", "severity": "alarm",
                        "message": f"the governor sits on its fuel limiter with the speed {100 * (1 - vote / tw.ecs.governor.setpoint):.1f} % "
                                   "low: load handed to the PMS load share (droop) until the engine holds its speed "
                                   "(data/protection.toml [load_acceptance])"})
            return True
        return fuel_faulty

    def _emit(self, ev: dict) -> None:
        self._rec.event(ev)

    def _protect_overspeed(self, t: float, out: dict) -> None:
        """Independent overspeed trip on the backup pickup (whatever the governor's sensor reads)."""
        if self.overspeed.update(self.supervisor.pickups.backup) and self.shutdown_time is None:
            self._shutdown(t, "ESS", f"independent overspeed trip: backup pickup {self.supervisor.pickups.backup:.1f} rpm "
                                     f"> {self.overspeed.limit:g} rpm (IACS UR M3.2, 115 % of rated): fuel cut off")

    def _shutdown(self, t: float, source: str, message: str) -> None:
        self.shutdown_time = t
        self.twin.fuel_on[0] = False
        self._emit({"time": t, "source": source, "kind": "shutdown", "signal": None, "severity": "shutdown",
                    "message": message})

    def _validate_control_sensors(self, t: float, out: dict) -> None:
        """ECS validation of the speed and boost readings; substitutes and reports on failure."""
        tw = self.twin
        gas = bool(tw.gas_mode[0])
        ref = math.nan
        if self.eds is not None and self.eds.reference:
            ref = float(self.eds.reference.get("charge_air_pressure", math.nan))
        cmd = getattr(tw, "ecs_commands", None)
        ewg = None if cmd is None else (float(cmd.waste_gate), float(tw._xs[EWG]))
        faulty = self._actuator_faulty()
        imposing = self.eds is not None and "waste_gate_valve" in (getattr(self.eds, "imposed", None) or {})
        if imposing != self._ewg_test_seen:  # the EDS's EWG test starts or ends: a new span for the boost follow check
            self._ewg_test_seen = imposing
            restart = getattr(self.supervisor.checks.get("charge_air_pressure"), "restart_follow", None)
            if restart is not None:
                restart()
        new = self.supervisor.update(t, self._boost_as_used(), float(out["engine_speed"]), load=float(tw.load[0]), gas_mode=gas,
                                     speed_setpoint=tw.ecs.governor.setpoint, boost_reference=ref, ewg=ewg,
                                     ewg_follows="waste_gate_valve" not in faulty, plant_normal=not faulty,
                                     fuel_limited=bool(np.asarray(tw.ecs.governor.fuel_limited).reshape(-1)[0]),
                                     known_transient=self.actuator_watch.commanded_move(t))
        if self.eds is not None and self.eds.speed_cf_check is not None:
            pk = self.supervisor.pickups
            self.eds.speed_cf_check.observe(t, self.measured.get("engine_speed", math.nan), pk.backup, pk.generator,
                                            float(tw.ecs.governor.setpoint))
        for f in new:
            self._report_sensor_failure(f)
        if self.supervisor.safe_stop and self.shutdown_time is None:
            self._shutdown(t, "ECS", "engine speed: primary pickup failed and the independent pickups disagree: no "
                                     "trustworthy speed, safe stop (IACS UR M3: shutdown on loss of speed control)")
        if self.supervisor.governor_hunting_unexplained and not self._hunting_warned:
            if self.actuator_watch.commanded_move(t):
                # the speed swings are the recovery from a fuel move the ECS commanded (control/actuator_watch.py)
                self.supervisor.governor_hunting_unexplained = False
            else:
                self._report_governor_hunting(t, gas)

    def _boost_as_used(self) -> dict:
        """The readings the ECS validation judges: the boost as the loop uses it (measured x its correction factor).

        The follow check compares the boost reading with its expected value over 40 s
        (protection.toml [boost_validation] follow_lag). A factor put in force inside that span moves the
        loop's target for the raw reading by 1 / CF - 1 (the EWG controller holds the corrected reading at
        its setpoint): judged raw, a -5.9 % boost gain corrected 20 s after a gas loading ramp "moved +1.4 %
        while the expected value moved +7.4 %" and was failed as frozen (campaign seed 2028, C2028-0133,
        C2028-0331). A frozen reading times a constant factor is still frozen."""
        cf = self.eds.correction_factors if self.eds is not None else {}
        if "charge_air_pressure" not in cf or "charge_air_pressure" in self.supervisor.substitutes:
            return self.measured
        seen = dict(self.measured)
        seen["charge_air_pressure"] = self.corrected.get("charge_air_pressure", self.measured["charge_air_pressure"])
        return seen

    def _detune_governor(self) -> None:
        g = self._prot["governor_fallback"]
        self.twin.ecs.governor.detune(float(g["kp_factor"]), float(g["ki_factor"]), float(g["kd_factor"]))

    def _report_fuel_actuator_lag(self, t: float, name: str, ratio: float) -> None:
        self._hunting_warned = True
        self._detune_governor()
        msg = (f"{name.replace('_', ' ')} lags its command (median change mismatch {ratio:.2f} of the command "
               f"change): actuator fault; governor on its detuned fallback gains so that the loop does not hunt")
        self.loop_detections.append({"time": t, "signal": name, "classification": "actuator_fault", "kind": "lag",
                                     "source": "ECS", "deviation": None, "message": msg})
        self._emit({"time": t, "source": "ECS", "kind": "actuator_fault", "signal": name, "severity": "alarm",
                    "message": msg, "classification": "actuator_fault"})
        self._ams_external(t, f"{name}_lag", name, "alarm", msg)

    def _report_governor_hunting(self, t: float, gas: bool) -> None:
        """The governor loop hunts while the speed reading follows the shaft: the fuel actuator lags.

        Reported once as an actuator fault of the mode's fuel actuator (kind ``hunting``); the governor
        switches to its detuned fallback gains (``data/protection.toml`` ``[governor_fallback]``).
        """
        self._hunting_warned = True
        name = "gas_admission_valve" if gas else "fuel_rack"
        self._detune_governor()
        msg = (f"governor loop hunting ({self.supervisor.speed_hunt.reversals} speed reversals beyond "
               f"+-{self.supervisor.speed_hunt.amplitude:.2g} rpm) while the speed reading follows the shaft: the "
               f"{name.replace('_', ' ')} lags its command: actuator fault; governor on its detuned fallback gains")
        self.loop_detections.append({"time": t, "signal": name, "classification": "actuator_fault", "kind": "hunting",
                                     "source": "ECS", "deviation": None, "message": msg})
        self._emit({"time": t, "source": "ECS", "kind": "actuator_fault", "signal": name, "severity": "alarm",
                    "message": msg, "classification": "actuator_fault"})
        self._ams_external(t, f"{name}_hunting", name, "alarm", msg)

    def _actuator_faulty(self) -> set[str]:
        faulty = set(self.actuator_watch.faulty)
        if self.eds is not None:
            mon = getattr(self.eds, "_act", None) or getattr(self.eds, "actuators", None)
            faulty |= set(getattr(mon, "faulty", {}) or {})
        return faulty

    def _report_sensor_failure(self, f) -> None:
        msg = (f"{f.signal}: control sensor failure ({f.kind}): {f.detail}; the ECS runs on the substitute "
               f"({'2-of-3 vote of the independent speed pickups' if f.signal == 'engine_speed' else 'charge air pressure from the turbocharger speed, or the expected value'}),"
               " no correction factor")
        det = {"time": f.time, "signal": f.signal, "classification": "sensor_failure", "kind": f.kind, "source": "ECS",
               "deviation": None if not math.isfinite(f.deviation) else float(f.deviation), "message": msg}
        self.loop_detections.append(det)
        self._emit({"time": f.time, "source": "ECS", "kind": "sensor_failure", "signal": f.signal, "severity": "alarm",
                    "message": msg, "classification": "sensor_failure", "failure": f.kind})
        self._ams_external(f.time, f"{f.signal}_sensor_failure", f.signal, "alarm", msg)
        if self.eds is not None and hasattr(self.eds, "set_sensor_status"):
            self.eds.set_sensor_status(f.signal, "failed", f.kind, t=f.time)

    def _report_ess_sensor_failure(self, ev: dict) -> None:
        """The ESS found the gas manifold pressure transmitter failed: a loop detection, an AMS alarm, the EDS told."""
        t, s = ev["time"], ev["signal"]
        self.loop_detections.append({"time": t, "signal": s, "classification": "sensor_failure", "kind": ev["failure"],
                                     "source": "ESS", "deviation": None, "message": ev["message"]})
        self._ams_external(t, f"{s}_sensor_failure", s, "alarm", ev["message"])
        if self.eds is not None and hasattr(self.eds, "set_sensor_status"):
            self.eds.set_sensor_status(s, "failed", ev["failure"], t=t)

    def _ams_external(self, t: float, name: str, signal: str, level: str, message: str) -> None:
        """An alarm raised by the loop's own logic (sensor failure, hunting), logged like an AMS limit."""
        ev = {"time": t, "source": "AMS", "kind": "alarm", "signal": signal, "severity": level, "level": level,
              "state": "raised", "message": f"{level.upper()} {name} raised: {message}", "name": name}
        self.ams.log.append(ev)
        self._emit(ev)
        self.alarms.append({"time": t, "signal": signal, "level": level, "state": "raised"})

    def _protection_view(self, out: dict) -> dict[str, float]:
        """What the AMS and ESS see: every measured reading (failed control sensors replaced by their
        substitutes: one alarm per cause), the calculated quantities and the valve positions."""
        view = dict(self.measured)
        for s, v in self.supervisor.substitutes.items():
            view[s] = v
        vote = self.supervisor.speed_vote
        if math.isfinite(vote):
            # the speed limits act on the 2-of-3 vote of the governor pickup, the backup pickup and the
            # generator frequency: one failed pickup neither alarms nor stops the engine (campaign seed 2028:
            # a +24-33 % gain on the governor pickup shut two healthy engines down in the 0.1 s before its
            # discrepancy to the vote was confirmed, C2028-0504 / -0666)
            view["engine_speed"] = vote
        view = self._calculated(view, out)
        view["gvu_valve_position"] = float(self.twin._xs[GVU])
        return view

    def _alarms_and_safety(self, t: float, out: dict) -> None:
        tw = self.twin
        gas = bool(tw.gas_mode[0])
        mode = "gas" if gas else "diesel"
        setpoints = {
            "gas_manifold_pressure_setpoint": out.get("gas_manifold_pressure_setpoint", math.nan),
            "charge_air_pressure_setpoint": out.get("charge_air_pressure_setpoint", math.nan),
        }
        view = self._protection_view(out)
        for ev in self.ams.update(t, view, mode=mode, load=float(tw.load[0]), setpoints=setpoints,
                                  failed=self._drift_substituted):
            self._emit(ev)
            self.alarms.append({"time": ev["time"], "signal": ev["signal"], "level": ev["level"], "state": ev["state"]})
        if self.ams.shutdown and self.shutdown_time is None:
            self._shutdown(t, "AMS", "engine shutdown: fuel cut off")
        leak = self.fos.gas_leak(t) if gas else 0.0  # diesel mode: gas supply shut off, pipe vented
        self._gas_detection(t, leak, gas, out)
        if gas:
            tw.gas_leak[0] = leak
            for ev in self.ess.update(t, view, mode=mode, setpoints=setpoints, gas_leak_kg_s=leak, load=float(tw.load[0]),
                                      lel=self.gas_monitor.reading, valve_faults=self._actuator_faulty(),
                                      gvu_flow=self.gas_monitor.gvu_metered,
                                      gvu_supply_pressure=float(tw.conditions.gvu_gas_pressure[0]),
                                      gvu_position=float(out.get("gvu_valve_position", math.nan)),
                                      gas_admitted=float(out.get("gas_mass_flow", math.nan))):
                self._emit(ev)
                if ev["kind"] == "sensor_failure":
                    self._report_ess_sensor_failure(ev)
            if self.ess.trip_requested:
                self._transfer_to_diesel(t, self.ess.trip_reason or "gas trip", self._rec)
                self.ess.acknowledge()
                tw.gas_leak[0] = 0.0  # gas supply shut off: the leak stops

    def _gas_detection(self, t: float, leak: float, gas: bool, out: dict) -> None:
        """Double-walled pipe gas detector (AMS alarm at 20 % LEL) and GVU mass balance: one detection per leak."""
        found = self.gas_monitor.update(t, self.dt, leak, gas_mode=gas, gvu_flow=float(out.get("gvu_mass_flow", math.nan)),
                                        admitted=float(out.get("gas_mass_flow", math.nan)),
                                        manifold_pressure=float(self.measured.get("gas_manifold_pressure", math.nan)))
        for f in found:
            if f["what"] == "alarm_cleared":
                ev = {"time": t, "source": "AMS", "kind": "alarm", "signal": "gas_leak", "severity": "alarm",
                      "level": "alarm", "state": "cleared", "message": f"ALARM gas_detection cleared: {f['message']}",
                      "name": "gas_detection"}
                self.ams.log.append(ev)
                self._emit(ev)
                self.alarms.append({"time": t, "signal": "gas_leak", "level": "alarm", "state": "cleared"})
                continue
            name = "gas_detection" if f["what"] == "alarm_raised" else "gas_flow_imbalance"
            if f["detection"]:
                self.loop_detections.append({"time": t, "signal": "gas_leak", "classification": "mechanical_failure",
                                             "kind": name, "component": "gas_piping", "source": "ESS", "deviation": None,
                                             "message": f["message"]})
            if f["what"] == "alarm_raised":
                self._ams_external(t, name, "gas_leak", "alarm", f["message"])
            elif f["detection"]:
                self._ams_external(t, name, "gas_leak", "warning", f["message"])
            else:
                self._emit({"time": t, "source": "ESS", "kind": "notice", "signal": "gas_leak", "severity": "warning",
                            "message": f["message"]})

    def _actuator_pairs(self) -> dict[str, tuple[float, float]]:
        """Command and position of every actuator [% of full scale; GAV: command vs delivered duration]."""
        tw = self.twin
        cmd = getattr(tw, "ecs_commands", None)
        if cmd is None or tw.commands is None:
            return {}
        full = tw.ecs.governor.full_scale[1]
        return {
            "fuel_rack": (float(cmd.rack), float(tw._xs[RACK])),
            "gas_admission_valve": (100.0 * float(cmd.gas_duration) / full, 100.0 * float(tw.commands.gas_duration) / full),
            "waste_gate_valve": (float(cmd.waste_gate), float(tw._xs[EWG])),
            "gvu_valve": (float(cmd.gvu_valve), float(tw._xs[GVU])),
        }

    def _watch_actuators(self, t: float) -> None:
        """Loop-side actuator watch, with or without the EDS: the fuel actuators' lag (a lag makes the governor
        hunt: the ECS reports it and detunes the governor) and command vs position of every actuator (a gas
        valve that does not follow is an ESS gas trip; the EDS's own monitor suspends its corrections)."""
        pairs = self._actuator_pairs()
        self.actuator_watch.note_ecs_state(t, speed_substituted="engine_speed" in self.supervisor.substitutes,
                                           limiter_share=self._limiter_share, gas_mode=bool(self.twin.gas_mode[0]))
        if not self._hunting_warned:
            for name, r in self.actuator_watch.update_lag(pairs, t):
                if self.eds is None or name not in self._actuator_faulty():
                    self._report_fuel_actuator_lag(t, name, r)
                break
        w = self.actuator_watch
        for name, err in w.update(t, pairs) + w.update_response(t, pairs) + w.update_delay(t, pairs):
            if w.how.get(name) == "delay":
                msg = (f"{name.replace('_', ' ')} moves {w.delays[name]:.2f} s behind its command (position lag "
                       f"behind its expected response, rms error {err:.2f} % of full scale): delayed actuator; "
                       "actuator fault; no sensor correction while it lasts")
            elif w.how.get(name) == "response":
                msg = (f"{name.replace('_', ' ')} does not respond to its command as it should (position "
                       f"{err:+.1f} % of full scale from its expected first-order response for {w.response_confirm:g} s: "
                       "delayed or sticking): actuator fault; no sensor correction while it lasts")
            else:
                msg = (f"{name.replace('_', ' ')} does not follow its command (error {err:+.1f} % of full scale for "
                       f"{w.limits(name)[1]:g} s): actuator fault; no sensor correction while it lasts")
            self.loop_detections.append({"time": t, "signal": name, "classification": "actuator_fault",
                                         "kind": w.how.get(name, "command"),
                                         "source": "ECS", "deviation": err / 100.0, "message": msg})
            self._emit({"time": t, "source": "ECS", "kind": "actuator_fault", "signal": name, "severity": "alarm",
                        "message": msg, "classification": "actuator_fault"})
            self._ams_external(t, f"{name}_actuator_fault", name, "alarm", msg)

    def _eds_view(self, out: dict) -> dict[str, float]:
        """What the EDS receives: the corrected readings; a failed control sensor as its raw reading when the
        EDS knows its status, else NaN (the EDS excludes NaN readings)."""
        view = self._calculated(self.corrected, out)
        tell = hasattr(self.eds, "set_sensor_status")
        for s in (*self.supervisor.substitutes, *self._drift_substituted):
            view[s] = self.measured[s] if tell else math.nan
        return view

    def _eds_cycle(self, t: float, out: dict) -> None:
        # the EDS diagnoses a running engine: after a shutdown (fuel cut off) the engine runs down and its
        # readings leave their ranges without any sensor being at fault
        if self.eds is None or t + 1e-9 < self._next_eds or self.shutdown_time is not None:
            return
        self._next_eds = t + self.eds_period
        view = self._eds_view(out)
        acts = self._actuator_pairs()
        for ev in self.eds.update(t, view, self._conditions(), acts):
            self._emit(ev)
            if ev.get("kind") == "sensor_failure" and ev.get("signal"):
                # the ESS acts on a gas manifold pressure transmitter the EDS calls failed (safe state: gas trip)
                self.ess.report_sensor_failure(t, ev["signal"], str(ev.get("failure") or "failed"), "EDS")
                self.ams.report_sensor_failure(ev["signal"])  # voted limits leave a failed reading out
        if self.eds.imposed != self._imposed_last:
            self.imposed_log += imposition_changes(t, self._imposed_last, self.eds.imposed)
            self._imposed_last = dict(self.eds.imposed)
        self._drift_failed_sensors(t)
        self._late_control_sensors(t)
        self._noisy_speed_sensor(t)
        self._speed_vote_failure(t)
        self._correct(t)  # a new correction factor acts from this step on

    def _speed_vote_failure(self, t: float) -> None:
        """The speed reading the EDS found contradicted by the independent pickups (a delayed or hunting
        reading, eds/speed_cf_check.py) runs on its substitute, the pickups' vote, from now on."""
        got = getattr(self.eds, "speed_vote_failure", None)
        sup = self.supervisor
        if got is None or sup.failed("engine_speed"):
            return
        new = sup.declare_failed(t, "engine_speed", got["kind"], math.nan, got["detail"])
        if new is None:
            return
        msg = (f"engine_speed: control sensor failed against the independent speed pickups ({got['kind']}, EDS): the ECS "
               "runs on the 2-of-3 vote of the independent speed pickups, no correction factor")
        self._emit({"time": t, "source": "ECS", "kind": "substitute", "signal": "engine_speed", "severity": "alarm",
                    "message": msg, "failure": got["kind"]})
        self._ams_external(t, "engine_speed_sensor_failure", "engine_speed", "alarm", msg)
        self.eds.set_sensor_status("engine_speed", "failed", got["kind"], t=t)

    def _noisy_speed_sensor(self, t: float) -> None:
        """The governor's speed pickup the EDS found noisy (its correction factor dropped) runs on its
        substitute from now on, the independent pickups' vote (a failed control sensor gets a substitute,
        never a factor; else the governor would hold the raw, possibly biased reading)."""
        sup = self.supervisor
        if sup.failed("engine_speed") or "engine_speed" not in getattr(self.eds, "_noisy", ()):
            return
        new = sup.declare_failed(t, "engine_speed", "noise", math.nan, "excessive noise (EDS variance test)")
        if new is None:
            return
        msg = ("engine_speed: control sensor failed by excessive noise (EDS): the ECS runs on the 2-of-3 vote of the "
               "independent speed pickups, no correction factor")
        self._emit({"time": t, "source": "ECS", "kind": "substitute", "signal": "engine_speed", "severity": "alarm",
                    "message": msg, "failure": "noise"})
        self._ams_external(t, "engine_speed_sensor_failure", "engine_speed", "alarm", msg)

    def _late_control_sensors(self, t: float) -> None:
        """A boost reading the EWG test found late runs on its substitute from now on.

        A late reading closes its loop through a dead time: the EWG loop on a boost reading delayed
        by 12 s oscillates until lambda trips gas (campaign seed 3001 C3001-0093: 1 057 K on the
        transfer), the governor on a late speed reading hunts. A delay is no bias (never a factor),
        and a loop on a late reading is not controlled: the ECS takes the substitute (speed: the
        independent pickups' vote; boost: the expected value, the EWG on its reference opening in
        gas mode), and the AMS raises the sensor failure alarm."""
        dets = getattr(self.eds, "detections", ())
        for d in dets[self._detections_seen:]:
            # only the EWG test's verdict (the boost reading did not move with its witness, the turbocharger
            # speed, within 3 s of the imposed step): the lag estimator's "reads late" on a load change also
            # answers a bias that starts near the change (seed 2028 C2028-0511, -0979), which still earns its factor
            if d.get("kind") != "delay" or "witness_change" not in d:
                continue
            sig = d.get("signal")
            new = self.supervisor.declare_failed(t, sig, "delay", math.nan, "reads late (EDS)")
            if new is None:
                continue
            sub = ("the 2-of-3 vote of the independent speed pickups" if sig == "engine_speed"
                   else "the expected charge air pressure (DD reference)")
            msg = (f"{sig}: control sensor reads late (EDS): its loop would act through a dead time; the ECS runs on "
                   f"{sub}, no correction factor")
            self._emit({"time": t, "source": "ECS", "kind": "substitute", "signal": sig, "severity": "alarm",
                        "message": msg, "failure": "delay"})
            self._ams_external(t, f"{sig}_sensor_failure", sig, "alarm", msg)
        self._detections_seen = len(dets)

    def _drift_failed_sensors(self, t: float) -> None:
        """A control sensor the EDS declared failed for its drift runs on its substitute from now on
        (engine speed: the independent pickups' vote; boost: the expected value), never on a factor."""
        got = getattr(self.eds, "drift_failures", ())
        for f in got[self._drift_failures_seen:]:
            new = self.supervisor.declare_failed(t, f["signal"], "drift", f["error"],
                                                 f"accumulated drift {f['error'] * 100:+.2f} % past "
                                                 f"{f['limit'] * 100:.0f} % (EDS)")
            if new is None:
                if f["signal"] not in self.supervisor.checks and f["signal"] not in self._drift_substituted:
                    self._drift_substituted.append(f["signal"])
                    self._emit({"time": t, "source": "UDS", "kind": "substitute", "signal": f["signal"],
                                "severity": "alarm", "failure": "drift",
                                "message": f"{f['signal']}: failed by its drift: its DD reference value is shown in its "
                                           "place (substitute), no correction factor; the AMS keeps its raw reading"})
                continue
            sub = ("the 2-of-3 vote of the independent speed pickups" if new.signal == "engine_speed"
                   else "the expected charge air pressure (DD reference)")
            msg = (f"{new.signal}: control sensor failed by its drift ({new.detail}): the ECS runs on {sub}, "
                   "no correction factor")
            self._emit({"time": t, "source": "ECS", "kind": "substitute", "signal": new.signal, "severity": "alarm",
                        "message": msg, "failure": "drift"})
            self._ams_external(t, f"{new.signal}_sensor_failure", new.signal, "alarm", msg)
        self._drift_failures_seen = len(got)

    def _step(self, k: int, steps: int, bar) -> bool:
        """One control step ``k``; False after the last record."""
        t = k * self.dt
        tw = self.twin
        tw.time = t
        self._apply_load(t)
        self.degradation.apply(tw, t)
        out = tw.outputs
        self._measure(t, out)
        for ev in self.fos.events(t):
            self._emit(ev)
        self._protect_overspeed(t, out)
        self._validate_control_sensors(t, out)
        self._correct(t)
        self._alarms_and_safety(t, out)
        self._watch_actuators(t)
        self._eds_cycle(t, out)
        if self._rec.due(t):
            self._rec.record(t, self._row(out))
        if k == steps:
            return False
        tw.step(self.corrected, self._actuator_hook)
        bar.update(self.dt)
        return True

    def run(self, out_dir: str | Path | None = None, *, force: bool = False, show_progress: bool | None = None) -> RunResult:
        """Run the scenario; write the record to ``out_dir`` (in memory when None)."""
        sc = self.scenario
        cols = _columns(self.eds is not None) + list(health_columns(self.degradation, 0.0))
        summary = base_summary(sc)
        rec = Recorder(out_dir, cols, force=force, summary=summary) if out_dir is not None else _MemoryRecorder(cols)
        self._rec = rec
        steps = int(round(sc.duration / self.dt))
        summary["engine"] = self.engine.name
        summary["load_model"] = self.load_model
        wall0 = _time.perf_counter()
        with using(self.engine), rec, self._record_on_stop(summary), progress(sc.duration, desc=sc.name, disable=(None if show_progress is None else not show_progress)) as bar:
            for note in self.notices:
                rec.event({"time": 0.0, "source": "UDS", "kind": "notice", "signal": None, "severity": "info", "message": note})
            for k in range(steps + 1):
                if not self._step(k, steps, bar):
                    break
            wall = _time.perf_counter() - wall0
            summary.update(self._summary(completed=True, reason="completed"))
            rec.finish(summary)
        data = rec.data() if callable(rec.data) else rec.data
        return RunResult(summary=summary, events=list(rec.events), columns=tuple(cols), data=data,
                         out_dir=Path(out_dir) if out_dir is not None else None, wall_time=wall)

    # ------------------------------------------------------------------ record
    @contextlib.contextmanager
    def _record_on_stop(self, summary: dict):
        """A run left by an exception (Ctrl-C, SIGTERM, a crash) still gets everything known so far.

        ``summary`` gets ``completed: false``, ``reason``, ``stopped_at`` [s] and the
        alarms, detections, corrections, messages and final values up to the stop;
        the recorder then writes it with the time series (atomically).
        """
        try:
            yield
        except BaseException as exc:
            reason = interrupt_reason(exc)
            try:
                summary.update(self._summary(completed=False, reason=reason))
            except Exception:  # the state itself may be what failed: keep the lists at least
                summary.update(completed=False, reason=reason, alarms=self.alarms, mode_changes=self.mode_changes,
                               shutdown_time=self.shutdown_time)
                if self.eds is not None:
                    summary.update(detections=list(self.eds.detections), corrections=list(self.eds.corrections),
                                   messages=list(self.eds.messages))
            summary["stopped_at"] = float(self.twin.time)
            raise

    def _row(self, out: dict) -> dict[str, float]:
        row = {k: out[k] for k in MONITORED}
        for k in PLANT_COLUMNS:
            if k in out:
                row[k] = out[k]
        for s in SENSORS:
            row[f"{s}_measured"] = self.measured[s]
            row[f"{s}_corrected"] = self.corrected[s]
        row["load_demanded"] = self.load_demanded
        row["load_applied"] = float(self.twin.load[0])
        row["backup_speed"] = self.supervisor.pickups.backup
        row["generator_speed"] = self.supervisor.pickups.generator
        row["charge_air_pressure_expected"] = self.supervisor.expected_boost
        if self.degradation:
            row.update(health_columns(self.degradation, float(self.twin.time)))
        if self.eds is not None and self.eds.reference:
            for m in MONITORED:
                row[f"{m}_reference"] = self.eds.reference.get(m, math.nan)
        return row

    def _summary(self, completed: bool, reason: str) -> dict[str, Any]:
        out = self.twin.outputs
        final = {k: float(out[k]) for k in (*MONITORED, "engine_speed")}
        d: dict[str, Any] = {
            "completed": completed,
            "reason": reason,
            "final": final,
            "final_measured": dict(self.measured),
            "final_corrected": dict(self.corrected),
            "alarms": self.alarms,
            "mode_changes": self.mode_changes,
            "shutdown_time": self.shutdown_time,
            "final_mode": "gas" if bool(self.twin.gas_mode[0]) else "diesel",
            "detections": sorted(self.loop_detections, key=lambda x: x["time"]),
            "control_sensor_status": {s: self.supervisor.status(s) for s in self.supervisor.checks},
            "load_limited": list(self.load_limits),
        }
        if self.degradation:
            # the injected truth (1 - severity per component), beside what the EDS estimated
            d["degradations_true"] = self.degradation.health_index(float(self.twin.time))
        if self.eds is not None:
            # one detection per cause: the EDS's echo of a failure the loop reported (set_sensor_status) is dropped
            # and an actuator fault the ECS's own watch reported is not reported twice
            mine = {(x["signal"], x["classification"]) for x in self.loop_detections}
            eds_dets = [x for x in self.eds.detections if not (
                (x.get("source") == "control-sensor validation" or x["classification"] == "actuator_fault")
                and (x["signal"], x["classification"]) in mine)]
            d["detections"] = sorted(eds_dets + self.loop_detections, key=lambda x: x["time"])
            d["corrections"] = list(self.eds.corrections)
            d["messages"] = list(self.eds.messages)
            d["final_reference"] = {k: float(v) for k, v in self.eds.reference.items() if k in MONITORED}
            d["correction_factors"] = dict(self.eds.correction_factors)
            if hasattr(self.eds, "drift_summary"):
                # per sensor found drifting: rate, state (tracking / held / stopped / failed), errors
                d["drifts"] = self.eds.drift_summary()
            if getattr(self.eds, "health", None) is not None:
                # the EDS's estimated health index per component (dftwin.eds.health): a trend before an alarm
                d["degradations_estimated"] = self.eds.health.summary()
            d["imposed"] = list(self.imposed_log)
        return d


def _check_cylinders(scenario: Scenario) -> None:
    """A degradation of more cylinders than the engine has (a scenario written for a larger engine)."""
    from ..errors import ScenarioError
    from ..faults.degradation import engine_cylinders

    n = engine_cylinders()
    for i, g in enumerate(scenario.degradations):
        if g.cylinders > n:
            raise ScenarioError(f"{scenario.source or scenario.name}: degradations[{i}].cylinders: {g.cylinders} is out of "
                                f"range for this engine; allowed: an integer >= 1 and <= {n} (the cylinders of the engine)")


def run_scenario(scenario: Scenario, out_dir: str | os.PathLike | None = None, *, force: bool = False, model=None,
                 eds_options: dict | None = None, show_progress: bool | None = None, dt: float = DEFAULT_DT,
                 engine: str | Path | EngineDataSet | None = None) -> RunResult:
    """Run one scenario through the UDS loop (see :class:`UnifiedDigitalSystem`) on ``engine``
    (a shipped name or a data set folder; default the engine in force, :func:`dftwin.engines.active`)."""
    uds = UnifiedDigitalSystem(scenario, model=model, eds_options=eds_options, dt=dt, engine=engine)
    return uds.run(out_dir, force=force, show_progress=show_progress)
