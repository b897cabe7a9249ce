"""Alarm limits (AMS) and gas-safety thresholds (ESS) as data.

The numbers live in ``dftwin/data/alarms.toml`` and ``dftwin/data/ess.toml``;
each number carries a ``source`` (public Wärtsilä 50DF / class-rule
literature, or ``"estimate: <reason>"``). This module reads and checks them;
:mod:`dftwin.safety.ams` and :mod:`dftwin.safety.ess` use them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from dftwin.errors import DftwinInputError
from dftwin.signals import MODES, SIGNALS
from dftwin.tomlio import field_error, finite_number, parse_toml, read_toml, show

LEVELS: tuple[str, ...] = ("warning", "alarm", "shutdown")
DIRECTIONS: tuple[str, ...] = ("high", "low")


@dataclass(frozen=True, eq=False)
class AlarmLimit:
    """One AMS alarm limit on a named signal.

    Parameters
    ----------
    signal : str
        Monitored signal (SIGNALS.md).
    level : str
        ``"warning"``, ``"alarm"`` or ``"shutdown"``.
    limit : float
        Threshold [signal unit]; with ``reference``, a threshold on
        ``signal - reference`` [signal unit].
    direction : str
        ``"high"`` (raise when above the limit) or ``"low"`` (below).
    delay : float
        Time the condition must hold without interruption before the alarm
        is raised [s].
    hysteresis : float
        Band the value must come back inside the limit by before the alarm
        clears [signal unit]: high alarms clear below ``limit - hysteresis``,
        low alarms above ``limit + hysteresis``.
    reference : str | None
        Name of a setpoint signal; the monitored quantity is then
        ``signal - reference``. Looked up in ``setpoints``, then in
        ``measured``.
    modes : tuple[str, ...] | None
        Modes in which the limit is active (``"gas"``, ``"diesel"``); None: all.
    load_range : tuple[float, float] | None
        Demanded load band in which the limit is active [% of MCR]; None: all.
    startup_inhibit : float
        The limit is inhibited for this long after the first update [s].
    clear_delay : float
        Off-delay: the value must stay back inside the limit (by the
        hysteresis) this long before the alarm clears [s] (ISA-18.2: against
        chattering alarms).
    name : str
        Identifier for the log (default ``<signal>_<direction>_<level>``).
    source : Mapping[str, str]
        Where each number comes from, by field name.
    vote : str | None
        A second signal that must agree (2-out-of-2 vote, e.g. the turbine
        outlet thermocouple for a turbine inlet limit); a reading called
        failed is left out and the other decides alone
        (:class:`dftwin.safety.ams.AlarmMonitor`).
    vote_limit : float | None
        The vote signal's threshold, same direction [vote signal unit].
    """

    signal: str
    level: str
    limit: float
    direction: str
    delay: float = 0.0
    hysteresis: float = 0.0
    reference: str | None = None
    modes: tuple[str, ...] | None = None
    load_range: tuple[float, float] | None = None
    startup_inhibit: float = 0.0
    clear_delay: float = 0.0
    name: str = ""
    source: Mapping[str, str] = field(default_factory=dict)
    vote: str | None = None
    vote_limit: float | None = None

    def __post_init__(self) -> None:
        where = f"alarm limit {self.name or self.signal!r}"
        if (self.vote is None) != (self.vote_limit is None):
            raise DftwinInputError(f"{where}: vote, vote_limit: only one given; allowed: both (a second signal and "
                                   "its threshold) or neither")
        if self.vote is not None:
            if self.reference is not None:
                raise DftwinInputError(f"{where}: vote: not allowed with reference; allowed: one of them")
            v = self.vote_limit
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise DftwinInputError(f"{where}: vote_limit: {v!r} is not a finite number; allowed: a finite number")
        if self.level not in LEVELS:
            raise DftwinInputError(f"{where}: level {self.level!r} not allowed; allowed: {', '.join(LEVELS)}")
        if self.direction not in DIRECTIONS:
            raise DftwinInputError(f"{where}: direction {self.direction!r} not allowed; allowed: high, low")
        for key in ("limit", "delay", "hysteresis", "startup_inhibit", "clear_delay"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise DftwinInputError(f"{where}: {key}: {v!r} is not a finite number; allowed: a finite number")
        for key in ("delay", "hysteresis", "startup_inhibit", "clear_delay"):
            if getattr(self, key) < 0.0:
                raise DftwinInputError(f"{where}: {key}: {getattr(self, key)!r} is out of range; allowed: >= 0")
        if self.modes is not None:
            modes = tuple(self.modes)
            bad = [m for m in modes if m not in MODES]
            if bad:
                raise DftwinInputError(f"{where}: modes {bad} not allowed; allowed: {', '.join(MODES)}")
            object.__setattr__(self, "modes", modes)
        if self.load_range is not None:
            lo, hi = (float(v) for v in self.load_range)
            if not lo <= hi:
                raise DftwinInputError(f"{where}: load_range: [{lo}, {hi}] has low > high; allowed: [low, high] with "
                                       "low <= high [% MCR]")
            object.__setattr__(self, "load_range", (lo, hi))
        if not self.name:
            object.__setattr__(self, "name", f"{self.signal}_{self.direction}_{self.level}")


_ALARM_KEYS = {
    "name", "signal", "level", "limit", "direction", "delay", "hysteresis", "reference",
    "modes", "load_range", "startup_inhibit", "clear_delay", "source", "description", "vote", "vote_limit",
}  # fmt: skip
_NEEDS_SOURCE = ("limit", "delay", "hysteresis", "load_range", "startup_inhibit", "clear_delay", "vote_limit")


def _read(path: str | Path | None, default: str) -> tuple[dict, str]:
    """The engine's ``default`` file (``path`` None) or ``path``, parsed (dftwin.tomlio: one error style)."""
    what = f"limits file like dftwin/data/{default}"
    if path is None:  # the file of the engine in force (dftwin.engines.active)
        from ..engines import active

        f = active().file(default.removesuffix(".toml"))
        where = f"dftwin/data/{default}" if f.name == default else f.name
        try:
            text = f.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise DftwinInputError(f"{where}: cannot read ({exc}); allowed: a readable UTF-8 {what}") from None
        return parse_toml(text, where, what=what, hint=f"see dftwin/data/{default}"), where
    return read_toml(path, what=what, hint=f"see dftwin/data/{default}"), str(path)


def _sourced_number(raw: Mapping, sec: str, key: str, where: str, bound: str | None) -> tuple[float, str]:
    """``[sec] key`` of an ESS file: a finite number with its ``source.key`` text.

    ``bound``: ``"positive"`` (> 0), ``"nonneg"`` (>= 0) or None (any finite number)."""
    d = raw.get(sec, {})
    w = f"{where} [{sec}]"
    if key not in d:
        raise field_error(w, key, "missing", "a number with its source")
    src = d.get("source", {})
    if not isinstance(src, Mapping) or not src.get(key):
        raise field_error(w, key, "no source", f'source.{key} = "..." beside it')
    v = finite_number(d, key, w, lo=-math.inf if bound is None else 0.0, lo_open=bound == "positive")
    return v, src[key]


def load_alarm_limits(path: str | Path | None = None) -> list[AlarmLimit]:
    """Read the AMS alarm limits.

    Parameters
    ----------
    path : str | Path | None
        A TOML file of ``[[alarm]]`` tables; None: ``dftwin/data/alarms.toml``.

    Returns
    -------
    list[AlarmLimit]
        In file order.

    Raises
    ------
    DftwinInputError
        Unknown key, unknown signal, bad value, or a number without a source.
    """
    raw, where = _read(path, "alarms.toml")
    entries = raw.get("alarm")
    if not isinstance(entries, list) or not entries:
        raise DftwinInputError(f"{where}: [[alarm]]: missing; allowed: at least one [[alarm]] table")
    out: list[AlarmLimit] = []
    for i, d in enumerate(entries):
        at = f"{where}: alarm {i + 1} ({d.get('name') or d.get('signal', '?')})"
        unknown = set(d) - _ALARM_KEYS
        if unknown:
            raise DftwinInputError(f"{at}: {sorted(unknown)[0]}: unknown key; allowed: {', '.join(sorted(_ALARM_KEYS))}")
        for key, allowed in (("signal", "a signal of data/signals.toml"), ("level", ", ".join(LEVELS)),
                             ("limit", "a number with its source"), ("direction", ", ".join(DIRECTIONS))):
            if key not in d:
                raise DftwinInputError(f"{at}: {key}: missing; allowed: {allowed}")
        for key in ("signal", "reference", "vote"):
            if key in d and d[key] not in SIGNALS:
                raise DftwinInputError(f"{at}: {key}: {d[key]!r} is not a signal; allowed: a signal of data/signals.toml")
        src = d.get("source", {})
        if not isinstance(src, dict):
            raise DftwinInputError(f"{at}: source: {show(src)} is not a table; allowed: a table of texts by field name")
        missing = [k for k in _NEEDS_SOURCE if k in d and not src.get(k)]
        if "delay" not in d or "hysteresis" not in d:
            raise DftwinInputError(f"{at}: delay, hysteresis: missing; allowed: both given, each with a source")
        if not src.get("limit"):
            missing.insert(0, "limit")
        if missing:
            raise DftwinInputError(f"{at}: source: none for {', '.join(sorted(set(missing)))}; allowed: "
                                  "source.<field> = \"...\" for each number")
        try:
            out.append(
                AlarmLimit(
                    signal=d["signal"],
                    level=d["level"],
                    limit=float(d["limit"]),
                    direction=d["direction"],
                    delay=float(d["delay"]),
                    hysteresis=float(d["hysteresis"]),
                    reference=d.get("reference"),
                    modes=tuple(d["modes"]) if "modes" in d else None,
                    load_range=tuple(d["load_range"]) if "load_range" in d else None,
                    startup_inhibit=float(d.get("startup_inhibit", 0.0)),
                    clear_delay=float(d.get("clear_delay", 0.0)),
                    name=d.get("name", ""),
                    source=dict(src),
                    vote=d.get("vote"),
                    vote_limit=float(d["vote_limit"]) if "vote_limit" in d else None,
                )
            )
        except (TypeError, ValueError) as exc:
            raise DftwinInputError(f"{at}: {exc}") from exc
    names = [a.name for a in out]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise DftwinInputError(f"{where}: name: duplicate {', '.join(sorted(dup))}; allowed: a unique name per [[alarm]]")
    return out


@dataclass(frozen=True)
class EssConfig:
    """Gas-safety (ESS) thresholds; all trips act in gas mode only.

    Parameters
    ----------
    pressure_low_deviation : float
        Trip when gas manifold pressure minus setpoint is below this [bar] ...
    pressure_low_delay : float
        ... for this long [s].
    pressure_high_deviation : float
        Trip when gas manifold pressure minus setpoint is above this [bar] ...
    pressure_high_delay : float
        ... for this long [s].
    gvu_deviation : float
        GVU supply loss: deviation below this [bar] ...
    gvu_valve_open : float
        ... while the GVU valve is open more than this [%] ...
    gvu_delay : float
        ... for this long [s].
    charge_air_margin : float
        GVU supply loss: gas manifold pressure below charge air pressure plus
        this margin [bar] ...
    charge_air_margin_delay : float
        ... for this long [s].
    lel_limit : float
        Gas leak: detector reading above this [% LEL] ...
    leak_delay : float
        ... for this long [s].
    room_volume : float
        Engine-room volume for the dilution model [m3].
    air_changes_per_hour : float
        Ventilation rate [1/h].
    gas_density : float
        Natural gas density at engine-room conditions [kg/m3].
    lel : float
        Lower explosive limit of the gas in air [vol %].
    lambda_low, lambda_high : float
        Safe air-fuel equivalence ratio window in gas mode [-] ...
    lambda_delay : float
        ... left for this long [s].
    lambda_load_range : tuple[float, float] | None
        Load band where the lambda window applies, when the caller gives the
        load [% of MCR].
    sensor_failure_delay : float
        Gas manifold pressure sensor NaN, missing or below its transmitter
        range for this long [s].
    valve_fault_delay : float
        A gas admission valve or the GVU valve reported not following its
        command for this long [s] (the watch has already confirmed it).
    gas_pressure_validation : Mapping[str, float] | None
        The ``[gas_pressure_validation]`` numbers of the gas manifold pressure
        transmitter's validation against the GVU valve
        (:class:`dftwin.safety.gas_pressure_validation.GasManifoldPressureValidation`);
        None: no such validation (only NaN / missing / below range).
    sensor_declared_delay : float | None
        ``[sensor_failure] declared_delay``: the delay once the transmitter
        has been *declared* failed (its validation or the EDS confirmed it
        already) [s]; None: ``sensor_failure_delay``.
    exhaust_temperature : Mapping[str, float] | None
        The ``[exhaust_temperature]`` numbers of the gas-mode exhaust
        temperature trip (``limit`` turbine inlet [K], ``vote_limit`` turbine
        outlet [K], ``delay`` [s]); None: no such trip.
    source : Mapping[str, str]
        Where each number comes from, ``"<section>.<key>"`` -> text.
    """

    pressure_low_deviation: float
    pressure_low_delay: float
    pressure_high_deviation: float
    pressure_high_delay: float
    gvu_deviation: float
    gvu_valve_open: float
    gvu_delay: float
    charge_air_margin: float
    charge_air_margin_delay: float
    lel_limit: float
    leak_delay: float
    room_volume: float
    air_changes_per_hour: float
    gas_density: float
    lel: float
    lambda_low: float
    lambda_high: float
    lambda_delay: float
    lambda_load_range: tuple[float, float] | None
    sensor_failure_delay: float
    valve_fault_delay: float = 0.0
    gas_pressure_validation: Mapping[str, float] | None = field(default=None, compare=False)
    exhaust_temperature: Mapping[str, float] | None = field(default=None, compare=False)
    sensor_declared_delay: float | None = None
    source: Mapping[str, str] = field(default_factory=dict, compare=False)


#: (section, key in file) -> EssConfig field
_ESS_FIELDS: dict[tuple[str, str], str] = {
    ("gas_pressure_low", "deviation"): "pressure_low_deviation",
    ("gas_pressure_low", "delay"): "pressure_low_delay",
    ("gas_pressure_high", "deviation"): "pressure_high_deviation",
    ("gas_pressure_high", "delay"): "pressure_high_delay",
    ("gvu_supply_loss", "deviation"): "gvu_deviation",
    ("gvu_supply_loss", "valve_open"): "gvu_valve_open",
    ("gvu_supply_loss", "delay"): "gvu_delay",
    ("gvu_supply_loss", "charge_air_margin"): "charge_air_margin",
    ("gvu_supply_loss", "charge_air_margin_delay"): "charge_air_margin_delay",
    ("gas_leak", "lel_limit"): "lel_limit",
    ("gas_leak", "delay"): "leak_delay",
    ("ventilation", "room_volume"): "room_volume",
    ("ventilation", "air_changes_per_hour"): "air_changes_per_hour",
    ("ventilation", "gas_density"): "gas_density",
    ("ventilation", "lel"): "lel",
    ("lambda", "low"): "lambda_low",
    ("lambda", "high"): "lambda_high",
    ("lambda", "delay"): "lambda_delay",
    ("lambda", "load_range"): "lambda_load_range",
    ("sensor_failure", "delay"): "sensor_failure_delay",
    ("gas_valve_fault", "delay"): "valve_fault_delay",
}
_POSITIVE = {"room_volume", "air_changes_per_hour", "gas_density", "lel"}

#: keys of ess.toml [gas_pressure_validation] (optional section) -> bound ("positive" / "nonneg")
_GAS_PRESSURE_VALIDATION: dict[str, str] = {
    "max_rate": "positive", "rate_count": "positive", "rate_window": "positive", "frozen_window": "positive",
    "frozen_noise_floor": "nonneg", "frozen_move": "positive", "discrepancy": "positive",
    "discrepancy_time": "nonneg", "estimate_time_constant": "positive", "min_valve_position": "nonneg",
    "follow_window": "positive", "follow_min": "positive", "follow_ratio": "positive", "follow_confirm": "positive",
    "follow_sub_mean": "positive", "follow_live_sigma": "positive", "shut_time": "positive", "shut_drop": "positive",
}  # fmt: skip
#: keys of ess.toml [exhaust_temperature] (optional section) -> bound
_EXHAUST_TEMPERATURE: dict[str, str] = {"limit": "positive", "vote_limit": "positive", "delay": "nonneg"}
_NONNEG = {f for f in _ESS_FIELDS.values() if f.endswith("delay")} | {"charge_air_margin", "lel_limit"}


def load_ess_config(path: str | Path | None = None) -> EssConfig:
    """Read the ESS thresholds.

    Parameters
    ----------
    path : str | Path | None
        A TOML file; None: ``dftwin/data/ess.toml``.

    Returns
    -------
    EssConfig

    Raises
    ------
    DftwinInputError
        Unknown section or key, missing or bad value, a number without a
        source, or an inconsistent window (``lambda low >= high``).
    """
    raw, where = _read(path, "ess.toml")
    fields = {**_ESS_FIELDS, **_GAS_FIELDS, **{("gas_pressure_validation", k): k for k in _GAS_PRESSURE_VALIDATION},
              **{("exhaust_temperature", k): k for k in _EXHAUST_TEMPERATURE}, ("sensor_failure", "declared_delay"): ""}
    sections = {s for s, _ in fields}
    unknown = set(raw) - sections
    if unknown:
        raise DftwinInputError(f"{where}: [{sorted(unknown)[0]}]: unknown section; allowed: {', '.join(sorted(sections))}")
    values: dict[str, object] = {}
    sources: dict[str, str] = {}
    for sec in sorted(sections):
        d = raw.get(sec, {})
        allowed = {k for s, k in fields if s == sec} | {"source", "description"}
        if not isinstance(d, Mapping):
            raise field_error(where, f"[{sec}]", f"{show(d)} is not a table", f"a table of {', '.join(sorted(allowed))}")
        bad = sorted(set(d) - allowed)
        if bad:
            raise field_error(f"{where} [{sec}]", bad[0], "unknown key", ", ".join(sorted(allowed)))
    for (sec, key), fname in _ESS_FIELDS.items():
        if fname == "lambda_load_range":
            d = raw.get(sec, {})
            if key not in d:
                values[fname] = None
                continue
            v = d[key]
            ok = isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                              and math.isfinite(x) for x in v) and v[0] <= v[1]
            if not ok:
                raise field_error(f"{where} [{sec}]", key, f"{v!r}", "[low, high] with low <= high [% MCR]")
            if not d.get("source", {}).get(key):
                raise field_error(f"{where} [{sec}]", key, "no source", f'source.{key} = "..." beside it')
            values[fname] = (float(v[0]), float(v[1]))
            sources[f"{sec}.{key}"] = d["source"][key]
            continue
        bound = "positive" if fname in _POSITIVE else "nonneg" if fname in _NONNEG else None
        values[fname], sources[f"{sec}.{key}"] = _sourced_number(raw, sec, key, where, bound)
    if "gas_pressure_validation" in raw:
        gpv = {}
        for key, bound in _GAS_PRESSURE_VALIDATION.items():
            gpv[key], sources[f"gas_pressure_validation.{key}"] = _sourced_number(
                raw, "gas_pressure_validation", key, where, bound)
        values["gas_pressure_validation"] = gpv
    if "declared_delay" in raw.get("sensor_failure", {}):
        values["sensor_declared_delay"], sources["sensor_failure.declared_delay"] = _sourced_number(
            raw, "sensor_failure", "declared_delay", where, "nonneg")
    if "exhaust_temperature" in raw:
        ext = {}
        for key, bound in _EXHAUST_TEMPERATURE.items():
            ext[key], sources[f"exhaust_temperature.{key}"] = _sourced_number(raw, "exhaust_temperature", key, where, bound)
        values["exhaust_temperature"] = ext
    if not values["lambda_low"] < values["lambda_high"]:
        raise field_error(f"{where} [lambda]", "low", f"{values['lambda_low']:g} is not below high "
                          f"{values['lambda_high']:g}", "low < high")
    if not values["pressure_low_deviation"] < 0.0 < values["pressure_high_deviation"]:
        raise field_error(where, "[gas_pressure_low] deviation, [gas_pressure_high] deviation",
                          f"{values['pressure_low_deviation']:g}, {values['pressure_high_deviation']:g}",
                          "low < 0 < high [bar]")
    return EssConfig(**values, source=sources)


@dataclass(frozen=True)
class GasDetectionConfig:
    """Gas detection of the ventilated double-walled gas pipe (``data/ess.toml``).

    Parameters
    ----------
    alarm_lel : float
        AMS gas-detection alarm above this reading [% LEL] ...
    alarm_delay : float
        ... for this long [s].
    alarm_hysteresis : float
        The reading must fall this far below ``alarm_lel`` to clear [% LEL] ...
    alarm_clear_delay : float
        ... for this long [s].
    annular_volume : float
        Volume of the ventilated annular space around the gas pipe and
        manifold [m3].
    air_changes_per_hour : float
        Extraction capacity of its ventilation fan [1/h].
    gas_density : float
        Gas density at annular-space conditions [kg/m3].
    lel : float
        Lower explosive limit of the gas in air [vol %].
    detector_time_constant : float
        First-order time constant of the gas detector [s].
    detector_range : float
        Top of the detector's measuring range [% LEL].
    meter_noise : float
        GVU flow meter noise, 1 sigma [fraction of reading].
    balance_window : float
        Averaging window of the GVU mass balance [s].
    balance_relative : float
        Imbalance threshold, fraction of the admitted gas [-] ...
    balance_absolute : float
        ... but at least this [kg/s] ...
    balance_delay : float
        ... over consecutive windows for this long [s].
    source : Mapping[str, str]
        Where each number comes from, ``"<section>.<key>"`` -> text.
    """

    alarm_lel: float
    alarm_delay: float
    alarm_hysteresis: float
    alarm_clear_delay: float
    annular_volume: float
    air_changes_per_hour: float
    gas_density: float
    lel: float
    detector_time_constant: float
    detector_range: float
    meter_noise: float
    balance_window: float
    balance_relative: float
    balance_absolute: float
    balance_delay: float
    source: Mapping[str, str] = field(default_factory=dict, compare=False)


#: (section, key in ess.toml) -> GasDetectionConfig field
_GAS_FIELDS: dict[tuple[str, str], str] = {
    ("gas_leak", "alarm_lel"): "alarm_lel",
    ("gas_leak", "alarm_delay"): "alarm_delay",
    ("gas_leak", "alarm_hysteresis"): "alarm_hysteresis",
    ("gas_leak", "alarm_clear_delay"): "alarm_clear_delay",
    ("double_wall_ventilation", "annular_volume"): "annular_volume",
    ("double_wall_ventilation", "air_changes_per_hour"): "air_changes_per_hour",
    ("double_wall_ventilation", "gas_density"): "gas_density",
    ("double_wall_ventilation", "lel"): "lel",
    ("double_wall_ventilation", "detector_time_constant"): "detector_time_constant",
    ("double_wall_ventilation", "detector_range"): "detector_range",
    ("gvu_flow_balance", "meter_noise"): "meter_noise",
    ("gvu_flow_balance", "window"): "balance_window",
    ("gvu_flow_balance", "relative"): "balance_relative",
    ("gvu_flow_balance", "absolute"): "balance_absolute",
    ("gvu_flow_balance", "delay"): "balance_delay",
}
_GAS_POSITIVE = {"annular_volume", "air_changes_per_hour", "gas_density", "lel", "detector_time_constant",
                 "detector_range", "balance_window", "balance_absolute"}

_gas_cache: dict[str, GasDetectionConfig] = {}  # per ESS file of the engine in force


def load_gas_detection_config(path: str | Path | None = None) -> GasDetectionConfig:
    """Read the gas-detection numbers of ``data/ess.toml`` (or another ESS file).

    Parameters
    ----------
    path : str | Path | None
        A TOML file; None: ``dftwin/data/ess.toml`` (read once).

    Returns
    -------
    GasDetectionConfig

    Raises
    ------
    DftwinInputError
        A missing key, a number without a source, a value out of range, or an
        alarm level not below the ESS trip level.
    """
    if path is None:
        from ..engines import active

        key = str(active().ess)
        if key in _gas_cache:
            return _gas_cache[key]
    raw, where = _read(path, "ess.toml")
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    for (sec, key), fname in _GAS_FIELDS.items():
        bound = "positive" if fname in _GAS_POSITIVE else "nonneg"
        values[fname], sources[f"{sec}.{key}"] = _sourced_number(raw, sec, key, where, bound)
    trip = raw.get("gas_leak", {}).get("lel_limit")
    if isinstance(trip, (int, float)) and not values["alarm_lel"] < float(trip):
        raise field_error(f"{where} [gas_leak]", "alarm_lel", f"{values['alarm_lel']:g} is not below lel_limit",
                          f"< {trip:g} % LEL")
    cfg = GasDetectionConfig(**values, source=sources)
    if path is None:
        _gas_cache[key] = cfg
    return cfg
