"""EDS settings (``data/eds.toml``) and expert knowledge (``data/expert_knowledge.toml``).

Both files are data an engineer edits; this module reads them, merges user
overrides key by key and checks every field, raising
:class:`~dftwin.errors.DataFileError` with the file, the field and the allowed
values for anything it cannot use.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DataFileError
from ..signals import MODES, MONITORED, SIGNALS
from ..tomlio import field_error, finite_number, read_data_toml, read_toml, show

#: The ECS controllers a sensor can feed.
CONTROLLERS = ("governor", "waste_gate", "gvu", "none")
#: How a sensor is corrected.
CORRECTIONS = ("governor_power", "direct", "impose_ewg", "none")
#: Expected-sign codes of the expert knowledge.
SIGN_CODES = {"+": 1, "-": -1, "~": 0}


def _read(name: str, path: str | Path | None) -> tuple[dict, str]:
    """The shipped ``data/<name>`` or the file ``path``, parsed (dftwin.tomlio: one error style)."""
    what = f"EDS settings file like data/{name}"
    if path is None:
        return read_data_toml(name, what=what, error=DataFileError)
    return read_toml(path, what=what, error=DataFileError, hint=f"see data/{name}"), str(path)


def _fail(where: str, field_: str, what: str, allowed: str) -> DataFileError:
    return field_error(where, field_, what, allowed, DataFileError)


def _merge(base: dict, over: Mapping) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


# ====================================================================== eds.toml
@dataclass
class EdsConfig:
    """Parsed and checked ``eds.toml`` (with overrides). See the file for the meaning.

    Attributes are the file's keys; ``raw`` keeps the merged dictionary.
    """

    raw: dict
    where: str
    cycle: float
    average_window: float
    action_interval: float
    load_exponent: float
    normal: float
    warning: float
    std_factor: float
    zone_overrides: dict[str, tuple[float, float]]
    inactive: dict[int, tuple[str, ...]]
    default_floor: float
    floor: dict[str, float]
    steady_window: float
    steady_spread: float
    steady_spread_overrides: dict[str, float]
    steady_scale: dict[str, float]
    settle_fraction: float
    settle_band: float
    cf_settle_band: float
    steady_keys: tuple[str, ...]
    load_tolerance: float
    frozen_window: float
    frozen_reference_change: float
    noise_flip_fraction: float
    failure_hold: float
    default_max_rate_span: float
    max_rate: dict[str, float]
    saturation: dict[str, tuple[float, float]]
    actuator_threshold: float
    actuator_response_time: float
    actuator_hold: float
    actuator_overrides: dict[str, tuple[float, float]]
    mechanical_threshold: float
    mechanical_min_parameters: int
    eligible_fraction: float
    controller_order: tuple[str, ...]
    weights: dict[str, float]
    max_deviation: float
    max_actions_per_sensor: int
    act_when_extrapolated: bool
    withdraw_step_tolerance: float = 0.4
    withdraw_step_min_z: float = 6.0
    withdraw_step_quiet: float = 0.25
    withdraw_fit_tolerance: float = 0.35
    #: [steady] noise_z: the spread test allows a key's window range up to this many standard deviations
    #: of its moving-averaged transmitter noise (0: off); folded into ``steady_scale``
    steady_noise_z: float = 0.0
    #: ``[steady.scale]`` as written, before the noise fold (a log's own steady-window test uses these:
    #: the noise scale belongs to the EDS gate's 1 s means, not to a trainer's trend test)
    steady_scale_table: dict = field(default_factory=dict)


def _num(d: Mapping, key: str, where: str, lo: float = -math.inf, hi: float = math.inf, *, positive: bool = False) -> float:
    """Field ``key`` of ``d``: a finite number in [lo, hi] (> 0 with ``positive``)."""
    lo_open = positive and lo <= 0.0
    return finite_number(d, key, where, lo=0.0 if lo_open else lo, hi=hi, lo_open=lo_open, error=DataFileError)


def _names(seq, where: str, key: str, allowed) -> tuple[str, ...]:
    if not isinstance(seq, (list, tuple)):
        raise _fail(where, key, f"{show(seq)} is not a list", "a list of signal names")
    for n in seq:
        if n not in allowed:
            raise _fail(where, key, f"unknown signal {show(n)}", ", ".join(sorted(allowed)))
    return tuple(seq)


def _table(d: Mapping, key: str, where: str) -> dict:
    v = d.get(key, {})
    if not isinstance(v, Mapping):
        raise _fail(where, f"[{key}]", f"{show(v)} is not a table", f"a table [{key}]")
    return dict(v)


def load_eds_config(overrides: Mapping | None = None, path: str | Path | None = None) -> EdsConfig:
    """Read ``eds.toml`` (the shipped one unless ``path``) and apply ``overrides``.

    Parameters
    ----------
    overrides : mapping, optional
        Same structure as the file; nested tables merge key by key
        (e.g. ``{"steady": {"window": 4.0}}``).
    path : str or Path, optional
        Another settings file.

    Raises
    ------
    DataFileError
        A missing or invalid field (the message names it).
    """
    raw, where = _read("eds.toml", path)
    if overrides:
        if not isinstance(overrides, Mapping):
            raise DataFileError(f"EDS config overrides: a {type(overrides).__name__}; allowed: a mapping like data/eds.toml")
        raw = _merge(raw, overrides)
        where = f"{where} (with overrides)"
    known = set(SIGNALS)
    zones = _table(raw, "zones", where)
    zw = f"{where} [zones]"
    normal = _num(zones, "normal", zw, 0.0, 1.0, positive=True)
    warning = _num(zones, "warning", zw, normal, 10.0)
    zone_over: dict[str, tuple[float, float]] = {}
    for name, z in _table(zones, "overrides", zw).items():
        w = f"{zw} overrides.{name}"
        if name not in MONITORED:
            raise _fail(zw, f"overrides.{name}", f"unknown monitored parameter {name!r}", ", ".join(MONITORED))
        if not isinstance(z, Mapping):
            raise _fail(zw, f"overrides.{name}", f"{show(z)} is not a table", "{ normal = ..., warning = ... }")
        n = _num(z, "normal", w, 0.0, 10.0, positive=True) if "normal" in z else normal
        zone_over[name] = (n, _num(z, "warning", w, n, 10.0) if "warning" in z else max(warning, n))
    exc = _table(raw, "exclusion", where)
    ew = f"{where} [exclusion]"
    inactive = {MODES[m]: _names(exc.get(m, []), ew, m, MONITORED) for m in MODES}
    floor = {}
    for name, v in _table(exc, "floor", ew).items():
        if name not in MONITORED:
            raise _fail(ew, f"floor.{name}", f"unknown monitored parameter {name!r}", ", ".join(MONITORED))
        floor[name] = _num({name: v}, name, f"{ew} floor", 0.0)
    st = _table(raw, "steady", where)
    sw = f"{where} [steady]"
    fa = _table(raw, "failure", where)
    fw = f"{where} [failure]"
    max_rate = {}
    for name, v in _table(fa, "max_rate", fw).items():
        if name not in known:
            raise _fail(fw, f"max_rate.{name}", "unknown signal", "a signal of data/signals.toml")
        max_rate[name] = _num({name: v}, name, f"{fw} max_rate", positive=True)
    sat = {}
    for name, v in _table(fa, "saturation", fw).items():
        if name not in known or not isinstance(v, list) or len(v) != 2:
            raise _fail(fw, f"saturation.{name}", f"{show(v)} for a signal {'known' if name in known else 'unknown'}",
                        "a signal of data/signals.toml = [low, high]")
        sat[name] = (float(v[0]), float(v[1]))
    fo = _table(fa, "follow", fw)
    unknown = sorted(set(fo) - {"load_change", "min_change", "ratio"})
    if unknown:
        raise _fail(fw, f"follow.{unknown[0]}", "unknown field", "load_change, min_change, ratio")
    for key, lo, hi in (("load_change", 0.5, 100.0), ("min_change", 1e-4, 1.0), ("ratio", 0.0, 1.0)):
        if key in fo:
            _num(fo, key, f"{fw} follow", lo, hi)
    ac = _table(raw, "actuator", where)
    aw = f"{where} [actuator]"
    a_thr = _num(ac, "threshold", aw, positive=True)
    a_rt = _num(ac, "response_time", aw, 0.0)
    a_over = {}
    for name, v in _table(ac, "overrides", aw).items():
        if not isinstance(v, Mapping):
            raise _fail(aw, f"overrides.{name}", f"{show(v)} is not a table", "{ threshold = ..., response_time = ... }")
        a_over[name] = (_num(v, "threshold", aw, positive=True) if "threshold" in v else a_thr,
                        _num(v, "response_time", aw, 0.0) if "response_time" in v else a_rt)
    iso = _table(raw, "isolation", where)
    iw = f"{where} [isolation]"
    order = iso.get("controller_order", list(CONTROLLERS))
    if not isinstance(order, list) or sorted(order) != sorted(CONTROLLERS):
        raise _fail(iw, "controller_order", f"{show(order) if not isinstance(order, list) else order}",
                    f"each of {', '.join(CONTROLLERS)} once")
    wt = _table(iso, "weights", iw)
    weights = {k: _num(wt, k, f"{iw} weights", 0.0) for k in ("main", "missing_main", "other", "either", "unexplained", "held")}
    co = _table(raw, "correction", where)
    cw = f"{where} [correction]"
    keys = _names(st.get("keys", []), sw, "keys", known)
    spread_over = {}
    for name, v in _table(st, "spread_overrides", sw).items():
        if name not in keys:
            raise _fail(sw, f"spread_overrides.{name}", "not one of the steady keys", ", ".join(keys))
        spread_over[name] = _num({name: v}, name, f"{sw} spread_overrides", positive=True)
    scale = {}
    for name, v in _table(st, "scale", sw).items():
        if name not in keys:
            raise _fail(sw, f"scale.{name}", "not one of the steady keys", ", ".join(keys))
        scale[name] = _num({name: v}, name, f"{sw} scale", 0.0)
    scale_table = dict(scale)
    noise_z = _num(st, "noise_z", sw, 0.0, 100.0) if "noise_z" in st else 0.0
    if noise_z > 0.0:
        avg = _num(raw, "average_window", where, 0.0)
        cyc = _num(raw, "cycle", where, positive=True)
        for name, v in steady_noise_scale(raw, keys, noise_z, max(1, round(avg / cyc)),
                                          {k: spread_over.get(k, _num(st, "spread", sw, positive=True)) for k in keys},
                                          where).items():
            scale[name] = max(scale.get(name, 0.0), v)
    stl = _table(st, "settling", sw)
    aew = co.get("act_when_extrapolated", False)
    if not isinstance(aew, bool):
        raise _fail(cw, "act_when_extrapolated", f"{show(aew)} is not a boolean", "true or false")
    return EdsConfig(
        raw=raw, where=where,
        cycle=_num(raw, "cycle", where, positive=True),
        average_window=_num(raw, "average_window", where, 0.0),
        action_interval=_num(raw, "action_interval", where, 0.0),
        load_exponent=_num(raw, "load_exponent", where, positive=True),
        normal=normal, warning=warning, std_factor=_num(zones, "std_factor", zw, 0.0),
        zone_overrides=zone_over, inactive=inactive,
        default_floor=_num(exc, "default_floor", ew, 0.0), floor=floor,
        steady_window=_num(st, "window", sw, 0.0), steady_spread=_num(st, "spread", sw, positive=True),
        steady_spread_overrides=spread_over, steady_scale=scale, steady_scale_table=scale_table,
        settle_fraction=_num(stl, "settle_fraction", f"{sw} settling", 0.0),
        settle_band=_num(stl, "settle_band", f"{sw} settling", 0.0),
        cf_settle_band=_num(stl, "cf_settle_band", f"{sw} settling", 0.0),
        steady_keys=keys, load_tolerance=_num(st, "load_tolerance", sw, 0.0),
        frozen_window=_num(fa, "frozen_window", fw, positive=True),
        frozen_reference_change=_num(fa, "frozen_reference_change", fw, 0.0),
        noise_flip_fraction=_num(fa, "noise_flip_fraction", fw, 0.0, 1.0),
        failure_hold=_num(fa, "hold", fw, 0.0),
        default_max_rate_span=_num(fa, "default_max_rate_span", fw, positive=True),
        max_rate=max_rate, saturation=sat,
        actuator_threshold=a_thr, actuator_response_time=a_rt, actuator_hold=_num(ac, "hold", aw, 0.0),
        actuator_overrides=a_over,
        mechanical_threshold=_num(iso, "mechanical_threshold", iw, positive=True),
        mechanical_min_parameters=int(_num(iso, "mechanical_min_parameters", iw, 1)),
        eligible_fraction=_num(iso, "eligible_fraction", iw, 0.0, 1.0),
        controller_order=tuple(order), weights=weights,
        max_deviation=_num(co, "max_deviation", cw, positive=True),
        max_actions_per_sensor=int(_num(co, "max_actions_per_sensor", cw, 1)),
        act_when_extrapolated=aew,
        withdraw_step_tolerance=_num(co, "withdraw_step_tolerance", cw, 0.0, 1.0) if "withdraw_step_tolerance" in co else 0.4,
        withdraw_step_min_z=_num(co, "withdraw_step_min_z", cw, positive=True) if "withdraw_step_min_z" in co else 6.0,
        withdraw_step_quiet=_num(co, "withdraw_step_quiet", cw, 0.0, 1.0) if "withdraw_step_quiet" in co else 0.25,
        withdraw_fit_tolerance=_num(co, "withdraw_fit_tolerance", cw, 0.0, 1.0) if "withdraw_fit_tolerance" in co else 0.35,
        steady_noise_z=noise_z,
    )


def steady_noise_scale(raw: Mapping, keys, z: float, n_average: int, spread: Mapping[str, float],
                       where: str) -> dict[str, float]:
    """Per steady key the scale [signal unit] below which its spread is noise (``[steady] noise_z``).

    The spread test of :class:`~dftwin.eds.steady.SteadyDetector` compares ``(max - min)`` of the
    moving-averaged key over the window with ``spread x max(|mean|, scale)``. A transmitter's noise
    is absolute: at low load its window range alone exceeds ``spread x |mean|`` (brake power at
    15 % gas load: 17.55 kW class noise and 48 kW governor fluctuation is 3.9 % of 1 316 kW per
    sample, a 1 s mean still 1.2 %) and the engine is never judged steady. With
    ``sigma = sqrt(class^2 + process^2)`` ([residuals.noise], [failure.noise.process_sigma]) the
    1 s mean has ``sigma / sqrt(n_average)``; ``z`` of those is the range the window of a steady
    engine reaches (white noise: the 99.99 % quantile of the range of a 10-sample moving average
    over 30 cycles is 6.8 sigma of the mean); the scale is that range over the key's spread.

    Parameters
    ----------
    raw : mapping
        The merged eds.toml.
    keys : sequence of str
        Steady keys.
    z : float
        Range in standard deviations of the moving-averaged noise [-].
    n_average : int
        Samples of the moving average [-].
    spread : mapping
        Per key its spread threshold [fraction].
    where : str
        For messages.

    Returns
    -------
    dict
        ``{key: scale}`` [signal unit] for the keys with a class noise.
    """
    res = raw.get("residuals", {})
    noise = res.get("noise", {}) if isinstance(res, Mapping) else {}
    fa = raw.get("failure", {})
    nz = fa.get("noise", {}) if isinstance(fa, Mapping) else {}
    proc = nz.get("process_sigma", {}) if isinstance(nz, Mapping) else {}
    out = {}
    for k in keys:
        if not isinstance(noise, Mapping) or k not in noise:
            continue
        cls = _num(noise, k, f"{where} [residuals.noise]", 0.0)
        pr = _num(proc, k, f"{where} [failure.noise.process_sigma]", 0.0) if isinstance(proc, Mapping) and k in proc else 0.0
        sig = math.hypot(cls, pr) / math.sqrt(max(1, int(n_average)))
        out[k] = z * sig / float(spread[k])
    return out


# ====================================================================== expert_knowledge.toml
@dataclass(frozen=True)
class SensorEffect:
    """What a fault of one sensor does in one mode (one row of the extended Table 5).

    Signs are those of the RD of each parameter when the sensor reads HIGH;
    0 means "either way".
    """

    sensor: str
    mode: int
    controller: str
    correction: str
    key: str
    main: dict[str, int]
    other: dict[str, int] = field(default_factory=dict)
    held: tuple[str, ...] = ()
    derived: bool = False  #: True for an entry generated for a directly compared sensor


@dataclass
class ExpertKnowledge:
    """The expert knowledge: per sensor and mode its :class:`SensorEffect`, labels, advice."""

    effects: dict[tuple[str, int], SensorEffect]
    labels: dict[str, str]
    devices: dict[str, str]
    advice: dict[str, str]
    calculated: dict[str, tuple[str, int]]
    where: str
    components: dict[str, str] = field(default_factory=dict)

    def for_mode(self, mode: int) -> list[SensorEffect]:
        """Every candidate entry of ``mode`` (explicit and directly compared)."""
        return [e for (s, m), e in self.effects.items() if m == mode]

    def label(self, sensor: str) -> str:
        return self.labels.get(sensor, sensor.replace("_", " ") + " sensor")

    def maintenance(self, sensor: str) -> str:
        if sensor in self.advice:
            return self.advice[sensor]
        if sensor in self.calculated:  # a calculated quantity is never a sensor to replace
            src = self.calculated[sensor][0]
            return (f"{sensor.replace('_', ' ')} is calculated from the {self.label(src)}: "
                    f"check that sensor ({self.maintenance(src)})")
        dev = self.devices.get(sensor, self.label(sensor))
        return f"recalibrate or replace the {dev} at the next opportunity"

    def component_advice(self, component: str) -> str:
        """Maintenance advice for a degraded engine component (``[components]``)."""
        return self.components.get(component, f"inspect the {component.replace('_', ' ')}")


def _signs(d, where: str, key: str) -> dict[str, int]:
    if not isinstance(d, Mapping):
        raise _fail(where, key, f"{show(d)} is not a table", 'a table name = "+" | "-" | "~"')
    out = {}
    for name, s in d.items():
        if name not in MONITORED:
            raise _fail(where, f"{key}.{name}", f"unknown monitored parameter {name!r}", ", ".join(MONITORED))
        if s not in SIGN_CODES:
            raise _fail(where, f"{key}.{name}", f"{show(s)} is not a sign", '"+", "-", "~"')
        out[name] = SIGN_CODES[s]
    return out


def load_expert_knowledge(path: str | Path | None = None, inactive: Mapping[int, tuple[str, ...]] | None = None
                          ) -> ExpertKnowledge:
    """Read ``expert_knowledge.toml`` and complete it with directly compared sensors.

    Parameters
    ----------
    path : str or Path, optional
        Another file (default: the shipped one).
    inactive : mapping mode -> names, optional
        Parameters excluded in each mode (``eds.toml`` [exclusion]); no direct
        entry is generated for them.

    Raises
    ------
    DataFileError
        Unknown sensor, parameter, controller, correction or sign.
    """
    raw, where = _read("expert_knowledge.toml", path)
    calculated: dict[str, tuple[str, int]] = {}
    for name, v in _table(raw, "calculated", where).items():
        if name not in MONITORED or not isinstance(v, list) or len(v) != 2 or v[0] not in SIGNALS or v[1] not in ("+", "-"):
            raise _fail(f"{where} [calculated]", name, f"{show(v)}" if name in MONITORED else "not a monitored parameter",
                        'a monitored parameter = [sensor, "+" | "-"]')
        calculated[name] = (v[0], SIGN_CODES[v[1]])
    labels, devices, advice = {}, {}, {}
    for name, v in _table(raw, "labels", where).items():
        if not isinstance(v, list) or len(v) != 2:
            raise _fail(f"{where} [labels]", name, f"{show(v)}", "[label, device]")
        labels[name], devices[name] = str(v[0]), str(v[1])
    effects: dict[tuple[str, int], SensorEffect] = {}
    for sensor, entry in _table(raw, "sensors", where).items():
        w = f"{where} [sensors.{sensor}]"
        sig = SIGNALS.get(sensor)
        if sig is None or not sig.sensor:
            raise _fail(f"{where} [sensors]", sensor, "not a sensor", "a sensor of data/signals.toml")
        if not isinstance(entry, Mapping):
            raise _fail(f"{where} [sensors]", sensor, f"{show(entry)} is not a table", "a table [sensors.NAME]")
        if "label" in entry:
            labels[sensor] = str(entry["label"])
        if "device" in entry:
            devices[sensor] = str(entry["device"])
        if "advice" in entry:
            advice[sensor] = str(entry["advice"])
        for mname, m in _table(entry, "modes", w).items():
            mw = f"{w} modes.{mname}"
            if mname not in MODES:
                raise _fail(w, f"modes.{mname}", "unknown mode", ", ".join(MODES))
            if not isinstance(m, Mapping):
                raise _fail(w, f"modes.{mname}", f"{show(m)} is not a table", "a table")
            ctl = m.get("controller", "none")
            if ctl not in CONTROLLERS:
                raise _fail(mw, "controller", f"{show(ctl)} is unknown", ", ".join(CONTROLLERS))
            corr = m.get("correction", "none")
            if corr not in CORRECTIONS:
                raise _fail(mw, "correction", f"{show(corr)} is unknown", ", ".join(CORRECTIONS))
            main = _signs(m.get("main", {}), mw, "main")
            other = _signs(m.get("other", {}), mw, "other")
            key = m.get("key")
            if key not in main or main[key] == 0:
                raise _fail(mw, "key", f"{show(key)} is not a main parameter with sign + or -",
                            ", ".join(k for k, v in main.items() if v) or "a main parameter with sign + or -")
            held = _names(m.get("held", []), mw, "held", MONITORED)
            effects[(sensor, MODES[mname])] = SensorEffect(sensor, MODES[mname], ctl, corr, key, main, other, held)
    inactive = inactive or {}
    for sensor in MONITORED:
        if not SIGNALS[sensor].sensor:
            continue
        for mode in MODES.values():
            if (sensor, mode) in effects or sensor in inactive.get(mode, ()):
                continue
            other = {c: s for c, (src, s) in calculated.items() if src == sensor}
            effects[(sensor, mode)] = SensorEffect(sensor, mode, "none", "direct", sensor, {sensor: 1}, other, derived=True)
    comps = raw.get("components", {})
    if not isinstance(comps, Mapping) or not all(isinstance(v, str) for v in comps.values()):
        raise _fail(where, "[components]", "an entry is not a text", 'component = "advice text"')
    return ExpertKnowledge(effects, labels, devices, advice, calculated, where, dict(comps))
