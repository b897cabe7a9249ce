"""Diagnose a recorded log with the EDS: the offline twin of the UDS loop.

:func:`diagnose_log` reads a log with its tag map, aligns it onto a grid,
runs the same :class:`~dftwin.eds.EngineDiagnostics` as the UDS over every grid
point (steady-state gating, monitoring, failures, isolation, discrimination)
and writes into ``out_dir``:

``events.jsonl``
    The EDS events, each with ``time`` [s from the log start] and ``time_utc``.
``summary.json``
    The log, grid, channel quality, which checks ran, the detections with
    their verdicts, the proposed correction factors with their uncertainty,
    the findings (one per sensor and classification).
``timeseries.parquet``
    Per grid point every logged signal, its DD reference and its zone.
``finding-<n>-<signal>.png``
    One report figure per finding: the signal, its reference band, the verdict.

Offline the EDS cannot act on the engine: a correction factor is a *finding*
("the speed reading is 3 % high: a CF of 0.971 would correct it"), never
applied to the readings; the engine in the log stays as it was. The U-2 check
that drives the EWG to its reference opening to reveal a boost-pressure error
cannot run on a log: that sensor is reported as suspected, without a factor.
Checks that need instantaneous samples (frozen, rate of change) are skipped
with a note when the log holds averages or samples further apart than
``data/logs.toml`` ``max_interval_for_frozen_rate``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections import deque
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataFileError, OutputPathError
from ..signals import MODE_NAMES, MONITORED, SIGNALS
from .align import AlignedLog, align, log_settings
from .coverage import CoverageModel, read_coverage
from .readers import read_log
from .tagmap import TagMap, load_tagmap

#: Files :func:`diagnose_log` writes (and replaces with ``force``).
OWNED = ("events.jsonl", "summary.json", "timeseries.parquet")
#: The condition inputs of the DD model.
_COND = ("load", "mode", "ambient_temperature", "air_cooler_coolant_temperature", "gvu_gas_pressure",
         "diesel_lhv", "gas_lhv")
#: Zone codes in the time series.
ZONE_CODES = {"normal": 0, "warning": 1, "alarm": 2, "excluded": -1, "failed": -3}


class OutputExistsError(OutputPathError):
    """The output directory holds results and ``--force`` was not given."""


class NoSteadyWindowError(DataFileError):
    """A log without (enough) steady windows to judge or to learn from."""


def longest_steady_demand(aligned: AlignedLog, tagmap: TagMap, load_tolerance: float) -> tuple[float, float]:
    """The longest stretch of the grid with the demand (load, mode) unchanged and no gap.

    Parameters
    ----------
    aligned : AlignedLog
    tagmap : TagMap
        For the load and mode constants of a map without those channels.
    load_tolerance : float
        Demand changes up to this are one demand [% of MCR].

    Returns
    -------
    (duration, start) : tuple of float
        Duration [s] (grid points x step) and its start [s from the log start]; (0, 0) for an empty log.
    """
    n = len(aligned)
    if not n:
        return 0.0, 0.0
    vals = aligned.values
    gap = np.zeros(n, bool)
    for k, v in vals.items():
        if k in MONITORED or k in _COND or k == "engine_speed":
            gap |= ~np.isfinite(v) & ~aligned.bad.get(k, np.zeros(n, bool))

    def demand(name):
        if name in vals:
            return vals[name]
        c = _conditions_row(aligned, tagmap, 0)[name]
        return np.full(n, c)

    load, mode = demand("load"), demand("mode")
    gap |= ~np.isfinite(load) | ~np.isfinite(mode)
    best, best_start, run, start, ref_load, ref_mode = 0, 0, 0, 0, math.nan, math.nan
    for i in range(n):
        if gap[i]:
            run = 0
            continue
        if run == 0 or mode[i] != ref_mode or abs(load[i] - ref_load) > load_tolerance:
            run, start, ref_load, ref_mode = 0, i, load[i], mode[i]
        run += 1
        if run > best:
            best, best_start = run, start
    return best * aligned.interval, float(aligned.time[best_start])


@dataclass
class DiagnosisResult:
    """What :func:`diagnose_log` produced: ``summary`` (summary.json), ``events``, ``out_dir``."""

    summary: dict
    events: list
    out_dir: Path
    aligned: AlignedLog | None = field(default=None, repr=False)


def prepare_out_dir(out_dir: Path, force: bool, owned=OWNED) -> None:
    """Create ``out_dir``; refuse one with results unless ``force`` (then remove only our files)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputExistsError(f"{out_dir}: exists and is not a directory")
    if out_dir.is_dir() and any(out_dir.iterdir()):
        if not force:
            raise OutputExistsError(f"{out_dir}: not empty; use --force to replace the results in it")
        for name in owned:
            (out_dir / name).unlink(missing_ok=True)
        for p in out_dir.glob("finding-*.png"):
            p.unlink()
    out_dir.mkdir(parents=True, exist_ok=True)


def load_reference(model: str | Path | None):
    """The reference model: a model directory (with ``coverage.json`` when trained from a log) or the default."""
    from ..ddmodel.default import load_default_model

    if model is None:
        return load_default_model(None), None
    if not isinstance(model, (str, Path)):
        return model, getattr(model, "coverage", None)
    cov = read_coverage(model)
    if cov is not None:
        from ..ddmodel import DDModel

        return CoverageModel(DDModel.load(model), cov), cov
    return load_default_model(str(model)), None


def _offline_knowledge(tmpdir: Path) -> Path:
    """The expert knowledge with the on-engine EWG test (``impose_ewg``) replaced by report-only."""
    text = resources.files("dftwin.data").joinpath("expert_knowledge.toml").read_text(encoding="utf-8")
    text = text.replace('correction = "impose_ewg"', 'correction = "none"')
    p = tmpdir / "expert_knowledge_offline.toml"
    p.write_text(text, encoding="utf-8")
    return p


def eds_overrides(aligned: AlignedLog, tagmap: TagMap, not_logged: list[str]) -> tuple[dict, dict]:
    """EDS settings for a log grid, and the notes saying which checks run.

    The EDS's windows are in seconds and its buffers in cycles; on a grid of ``dt`` the cycle is
    ``dt`` and every window holds at least ``min_window_samples_*`` samples (``data/logs.toml``).
    """
    from ..eds.config import load_eds_config

    cfg = load_eds_config()
    st = log_settings()["eds"]
    dt = aligned.interval
    avg = aligned.statistic != "inst"
    n_min = st["min_window_samples_avg" if avg else "min_window_samples_inst"]
    win = max(cfg.steady_window, n_min * dt)
    # The EDS's own frozen test is replaced by the raw-sample test (frozen_findings): its window is set longer
    # than the log, so it can never fire (the EDS keeps a block of that many cycles: not an "infinite" window)
    never_frozen = float(aligned.time[-1] - aligned.time[0]) + 2.0 * dt if len(aligned) else 2.0 * dt
    over: dict = {
        "cycle": dt,
        "average_window": dt if avg else max(cfg.average_window, st["min_average_samples_inst"] * dt),
        "steady": {"window": win, "load_tolerance": tagmap.load_tolerance or st["load_tolerance"],
                   "spread_window": win if avg else min(win, max(cfg.steady_window, st["spread_window_samples_inst"] * dt)),
                   "settle_window": win if avg else min(win, max(st["settle_window"] or cfg.steady_window, 3 * dt)),
                   "unsettled_window": win},
        "load_exponent": tagmap.load_exponent,
    }
    notes = {}
    fast = not avg and dt <= st["max_interval_for_frozen_rate"]
    if fast:
        # the EDS's own frozen test also calls a reading frozen when it is constant after having shown
        # noise; a logger's resolution makes a quiet channel constant, so on logs only the
        # reference-moved criterion is used, on the raw samples (:func:`frozen_findings`)
        over["failure"] = {"frozen_window": never_frozen}
        notes["frozen"] = (f"active on the raw samples: constant for at least {max(cfg.frozen_window, n_min * dt):g} s "
                           f"while the DD reference moved by more than {cfg.frozen_reference_change:.0%} (and 3 "
                           "resolution steps), or after noise of at least 3 resolution steps (a quiet channel "
                           "dithering by one step of the logger's resolution is not noise)")
        notes["frozen_window_s"] = max(cfg.frozen_window, n_min * dt)
        notes["frozen_not_checked"] = (f"{', '.join(sorted(cfg.raw.get('failure', {}).get('position_feedback', {})))}: "
                                       "actuator position feedbacks, judged online by command against position; a log "
                                       "holds no commands")
        notes["rate"] = f"active (over {dt:g} s samples)"
    else:
        why = ("the log holds averages" if avg else f"samples {dt:g} s apart") + \
              f" (needs instantaneous samples at most {st['max_interval_for_frozen_rate']:g} s apart)"
        over["failure"] = {"frozen_window": never_frozen, "default_max_rate_span": 1e12,
                           "max_rate": {k: 1e12 for k in cfg.max_rate}}
        # a stuck transmitter still shows as exactly constant samples while the engine (and the reference)
        # moves; "constant after noise" cannot be told from a smooth average
        notes["frozen"] = (f"partly: the noise-then-constant test skipped: {why}; checked: constant for at least "
                           f"{max(cfg.frozen_window, n_min * dt):g} s while the DD reference moved by more than "
                           f"{cfg.frozen_reference_change:.0%}")
        notes["frozen_window_s"] = max(cfg.frozen_window, n_min * dt)
        notes["frozen_noise_test"] = False
        notes["rate"] = f"skipped: {why}"
    # The excess-noise test (eds/noise_check.py) compares second differences with the class noise plus the
    # process's own fluctuation measured at the EDS cycle (0.1 s); on a coarser grid a transient of the engine
    # moves the second differences by (dt / cycle)^2 more (measured: a speed pickup's +4 % gain, diesel 90 %,
    # 1 s log: the governor's response read as noise, std 0.85 rpm = 8.3 x class, a false failure that withheld
    # the factor). Without the allowance for the grid it is skipped, and `checks` says so.
    if dt > cfg.cycle * (1.0 + 1e-9):
        over["failure"]["noise"] = {"enabled": False}
        notes["noise"] = (f"skipped: samples {dt:g} s apart; the excess-noise test's healthy allowance is measured at "
                          f"the EDS cycle ({cfg.cycle:g} s)")
    else:
        notes["noise"] = "active"
    notes["out_of_range"] = "active" if not avg else "active on the averages (a short wire break may average out)"
    exc = {}
    for mname, mcode in (("diesel", 1), ("gas", 2)):
        exc[mname] = sorted(set(cfg.inactive.get(mcode, ())) | set(not_logged))
    over["exclusion"] = exc
    notes["steady_window_s"] = win
    notes["eds_cycle_s"] = dt
    return over, notes


def _utc(aligned: AlignedLog, t: float) -> str:
    return pd.Timestamp(round((aligned.t0 + t) * 1000.0), unit="ms", tz="UTC").isoformat()


def diagnose_log(log: str | Path, tags: str | Path | TagMap, out_dir: str | Path, *, model=None, force: bool = False,
                 interval: float | None = None, figures: bool = True, progress: bool | None = None) -> DiagnosisResult:
    """Run the EDS over a recorded log (see the module text).

    Parameters
    ----------
    log : str or Path
        The log (CSV, Parquet, ISO 19848 JSON).
    tags : str, Path or TagMap
        Its tag map (TOML, ``builtin:<name>`` or ISO 19848 DataChannelList JSON).
    out_dir : str or Path
        Output directory (refused when not empty, unless ``force``).
    model : str, Path or model, optional
        Reference model directory or object (default: the shipped model of the twin's 9L50DF).
    force : bool
        Replace earlier results in ``out_dir``.
    interval : float, optional
        Grid step [s] (default: the median update cycle of the map's channels).
    figures : bool
        Write one figure per finding.
    progress : bool, optional
        Progress bars (default: when stderr is a terminal).

    Returns
    -------
    DiagnosisResult
    """
    from ..eds import EngineDiagnostics

    out = Path(out_dir)
    m = load_tagmap(tags)
    log = Path(log)
    from ..outpath import check_out_dir

    check_out_dir(out, force=force, owned=(*OWNED, "finding-*.png"))  # before any work
    raw = read_log(log, m, progress=progress)
    aligned = align(raw, m, interval=interval)
    ref_model, cov = load_reference(model)
    logged = set(aligned.values)
    not_logged = [p for p in MONITORED if p not in logged]
    over, notes = eds_overrides(aligned, m, not_logged)
    tol = over["steady"]["load_tolerance"]
    longest, at = longest_steady_demand(aligned, m, tol)
    if longest < notes["steady_window_s"] - 1e-9:
        raise NoSteadyWindowError(
            f"{log}: no steady window: the longest stretch with the demand unchanged (load within {tol:g} %, same "
            f"mode) and every channel fresh is {longest:g} s (from {_utc(aligned, at) if len(aligned) else '-'}), "
            f"the EDS needs {notes['steady_window_s']:g} s; nothing can be judged")
    prepare_out_dir(out, force)
    with tempfile.TemporaryDirectory() as td:
        over["expert_knowledge"] = str(_offline_knowledge(Path(td)))
        eds = EngineDiagnostics(ref_model, over)
    flat = raw if notes.get("frozen_noise_test") is False else None
    res = _run(eds, ref_model, aligned, m, not_logged, progress, flat_raw=flat)
    if "frozen_window_s" in notes:
        res["frozen"] = frozen_findings(raw, aligned, m, res, eds, notes["frozen_window_s"],
                                        noise_test=notes.get("frozen_noise_test", True))
    else:
        res["frozen"] = []
    # a failed speed pickup against the independent pickups: like a frozen sensor, no factor, excluded
    res["frozen"] = sorted([*res["frozen"], *discrepancy_findings(aligned)], key=lambda d: d["time"])
    notes["speed_discrepancy"] = (
        "active: the governor speed pickup against the vote of the backup pickup and the generator speed"
        if all(k in aligned.values for k in ("engine_speed", "backup_speed", "generator_speed")) else
        "skipped: the log carries no two independent speed pickups (backup_speed, generator_speed)")
    summary = _summary(res, eds, aligned, m, raw, log, notes, not_logged, cov, ref_model)
    _write(out, res, summary, aligned)
    if figures:
        summary["figures"] = _figures(out, res, summary, aligned, eds)
        _atomic_json(out / "summary.json", summary)
    if not summary["judged"] and not summary["reference"]["outside_coverage_events"]:
        # (outside the coverage of a log-trained reference the log is not bad data: judgement is suspended and
        # the summary says so)
        raise NoSteadyWindowError(f"{log}: {summary['no_steady_window']} (the steady-state test of the EDS; "
                                  f"{out / 'summary.json'} and the time series say where it failed)")
    return DiagnosisResult(summary=summary, events=res["events"], out_dir=out, aligned=aligned)


def _conditions_row(aligned: AlignedLog, m: TagMap, i: int) -> dict:
    c = {}
    for name in _COND:
        if name in aligned.values:
            c[name] = float(aligned.values[name][i])
        elif name in m.constants:
            c[name] = m.constants[name].value
        else:
            c[name] = float(SIGNALS[name].default) if name in SIGNALS and SIGNALS[name].default is not None else math.nan
    return c


def flat_over(raw, signal: str, t_end: float, span: float, t0: float) -> bool:
    """True when ``signal``'s raw samples of the ``span`` s up to ``t_end`` [s from the log start] are all equal.

    On averages (or sparse samples) the frozen test has no noise to go by: a transmitter stuck at its last value
    and a biased live one both read off the reference by a constant. Exactly equal samples over the window a
    factor is taken from cannot be told from a frozen reading, so no factor is proposed from them
    (``data/logs.toml [eds] flat_min_samples``: at least that many samples; a live transmitter's averages move
    by its noise / sqrt(samples per period), above the logger's resolution).
    """
    cs = raw.channels.get(signal)
    if cs is None:
        return False
    t = cs.time - t0
    v = cs.value[(t >= t_end - span - 1e-6) & (t <= t_end + 1e-6)]
    v = v[np.isfinite(v)]
    return v.size >= int(log_settings()["eds"]["flat_min_samples"]) and bool(np.all(v == v[0]))


def _run(eds, ref_model, aligned: AlignedLog, m: TagMap, not_logged, progress, *, flat_raw=None) -> dict:
    """The EDS over every grid point; gaps (a channel without a fresh sample) are not judged.

    ``flat_raw``: the raw log, when a factor on a sensor whose samples over the judgement window are all equal
    is to be withheld (averaged or sparse logs: :func:`flat_over`)."""
    import sys

    from tqdm.auto import tqdm

    from ..uds.simulation import CALCULATED

    readings_names = [n for n in aligned.values if n in MONITORED or n == "engine_speed"]
    cond_names = [n for n in _COND if n in aligned.values]
    vals = {n: aligned.values[n] for n in aligned.values}
    bad = aligned.bad
    n = len(aligned)
    # a grid point is a gap when a channel has no sample there (stale), as opposed to a bad sample
    gap = np.zeros(n, bool)
    for k in (*readings_names, *cond_names):
        gap |= ~np.isfinite(vals[k]) & ~bad[k]
    mon = list(MONITORED)
    ref = np.full((n, len(mon)), np.nan)
    zone = np.full((n, len(mon)), -2, np.int8)
    steady = np.zeros(n, bool)
    events: list[dict] = []
    win_n = max(1, int(round(eds.config.steady_window / aligned.interval)))
    recent: deque = deque(maxlen=win_n)
    proposals: list[dict] = []
    last_read = None
    virtual: dict[str, float] = {}
    last_t = 0.0
    in_gap = False
    gaps: list[list[float]] = []
    skip = {"sensor_failure", "sensor_recovered"}
    disable = (not sys.stderr.isatty()) if progress is None else (not progress)
    t = aligned.time
    for i in tqdm(range(n), desc="EDS over the log", disable=disable, leave=False, mininterval=0.5):
        if gap[i]:
            if not in_gap:
                gaps.append([float(t[i]), float(t[i])])
            gaps[-1][1] = float(t[i])
            in_gap = True
            continue
        rd = {k: float(vals[k][i]) for k in readings_names}
        for sname, fac in virtual.items():  # what the reading would be with the proposed factor
            if sname in rd:
                rd[sname] *= fac
            for cname, (src, expo) in CALCULATED.items():
                if src == sname and cname in rd:
                    rd[cname] *= fac**expo
        cond = _conditions_row(aligned, m, i)
        if in_gap and last_read is not None:
            # restart the steady window after the gap (no reference for one cycle): a window must not
            # join samples from before and after a hole in the log
            # (at the last good time: the rate check then sees the change over the whole gap)
            eds.update(last_t + 1e-3 * aligned.interval, last_read, {**cond, "load": math.nan}, {})
            events.append({"time": float(t[i]), "source": "LOG", "kind": "gap", "signal": None, "severity": "info",
                           "message": f"log gap {gaps[-1][0]:g}-{gaps[-1][1]:g} s: no sample of every channel; "
                                      "judgement restarts after a full steady window"})
            recent.clear()
        after_gap = in_gap
        in_gap = False
        evs = eds.update(float(t[i]), rd, cond, {})
        recent.append(rd)
        last_read = rd
        last_t = float(t[i])
        for ev in evs:
            if ev.get("kind") in skip and ev.get("signal") in not_logged:
                continue
            if after_gap and ev.get("kind") == "reference" and ev.get("severity") == "info":
                continue  # the restart cycle's own "no reference" was not reported either
            if ev.get("kind") == "reference" and "coverage" in ev.get("message", ""):
                ev["kind"] = "coverage"
            if ev.get("kind") == "correction":
                s = ev["signal"]
                eff = eds.knowledge.effects.get((s, int(round(cond.get("mode", 1)))))
                prop = _proposal(eds, ref_model, s, ev, cond, list(recent), aligned)
                if flat_raw is not None and flat_over(flat_raw, s, float(t[i]), eds.config.steady_window, aligned.t0):
                    # no variation at all over the window: possibly frozen; a finding without a factor
                    eds.correction_factors.pop(s, None)
                    prop["flat"] = True
                    prop["virtual"] = False
                    proposals.append(prop)
                    ev["kind"] = "flat_reading"
                    ev["message"] = (f"{s}: every sample of the {eds.config.steady_window:g} s window equal: possibly "
                                     "frozen (averaged data cannot show it); no correction factor proposed")
                    events.append(ev)
                    continue
                if eff is not None and eff.controller == "none":
                    # a sensor that feeds no controller: the engine does not react to its reading, so the
                    # proposed factor is applied to the logged reading from here on, exactly as online
                    virtual[s] = eds.correction_factors.get(s, 1.0)
                    prop["virtual"] = True
                else:
                    # a control sensor: online the engine would move; offline it cannot, so the factor is
                    # a finding only and the EDS goes on judging the uncorrected readings
                    eds.correction_factors.pop(s, None)
                    prop["virtual"] = False
                proposals.append(prop)
                ev["kind"] = "proposed_correction"
                ev["message"] = ev["message"].replace("correction applied to", "correction factor proposed for") + \
                    " (offline: a finding, not applied)"
            elif ev.get("kind") == "transient" and "correction applied" in ev.get("message", ""):
                ev["message"] = ev["message"].replace("correction applied", "finding recorded, window restarted")
            elif ev.get("kind") == "confirmed":
                ev["kind"] = "episode_end"
                ev["message"] = "every active monitored parameter back within its normal band"
            events.append(ev)
        steady[i] = eds.steady
        st = eds.status()
        r = eds.reference
        for j, p in enumerate(mon):
            ref[i, j] = r.get(p, math.nan) if r else math.nan
            z = st["parameters"].get(p, {}).get("zone")
            zone[i, j] = ZONE_CODES.get(z, -2)
    return {"events": events, "proposals": proposals, "ref": ref, "zone": zone, "steady": steady, "gaps": gaps,
            "gap_mask": gap, "monitored": mon, "not_logged": list(not_logged)}


def frozen_findings(raw, aligned: AlignedLog, m: TagMap, res: dict, eds, window: float, *,
                    noise_test: bool = True) -> list[dict]:
    """Sensor channels whose raw samples stay exactly constant for ``window`` s while their DD reference moves.

    The reference must move by more than ``frozen_reference_change`` (data/eds.toml) and by more than
    three logger resolution steps, relative to the reading. A constant value at an actuator stop
    (``[failure.saturation]``) is not frozen.
    """
    cfg = eds.config
    fst = log_settings()["eds"]
    mon = res["monitored"]
    out = []
    # an actuator's position feedback is judged online by command against position, not as frozen: a log holds no
    # commands, and a position that stays put because its controller's input is stuck is no transmitter failure
    feedback = set(cfg.raw.get("failure", {}).get("position_feedback", {}))
    for sig, cs in raw.channels.items():
        if sig not in mon or not (SIGNALS[sig].sensor) or sig in feedback:
            continue
        j = mon.index(sig)
        v = cs.value
        t = cs.time - aligned.t0
        if v.size < 3:
            continue
        same = np.concatenate(([False], (np.diff(v) == 0) & np.isfinite(v[1:])))
        # runs of equal consecutive samples: [a, b]
        starts = np.flatnonzero(same & ~np.concatenate(([False], same[:-1])))
        conv = m.converter(cs.channel)
        res_step = abs(float(conv(np.array([cs.channel.resolution or 0.0]))[0] - conv(np.array([0.0]))[0]))
        sat = cfg.saturation.get(sig)
        for a1 in starts:
            a = a1 - 1
            b = a1
            while b + 1 < v.size and same[b + 1]:
                b += 1
            if t[b] - t[a] < window - 1e-9:
                continue
            val = float(v[a])
            if sat is not None and val in sat:
                continue
            g = (aligned.time >= t[a]) & (aligned.time <= t[b])
            r = res["ref"][g, j]
            r = r[np.isfinite(r)]
            if r.size < 2 or not val:
                continue
            moved = float(np.abs(r - r[0]).max()) / abs(val)
            # noise before the run, well above the logger's resolution: a live sensor that went dead
            pre = v[(t >= t[a] - window) & (t < t[a])]
            d = np.diff(pre[np.isfinite(pre)])
            noisy = False
            if noise_test and d.size >= 5:
                flips = np.count_nonzero(d[1:] * d[:-1] < 0)
                noisy = (np.count_nonzero(d) >= 0.5 * d.size and flips >= cfg.noise_flip_fraction * max(1, np.count_nonzero(d))
                         and float(np.std(d)) >= 3.0 * max(res_step, 1e-12))
                if not noisy:
                    # the channel's own history: how often a live sample repeated the previous one (Laplace
                    # estimate over up to `frozen_history_windows` windows before the run); a run of L repeats
                    # that the live channel would show with a probability below `frozen_run_probability` is frozen
                    # Only a history whose changes look like noise counts: at least 10 changes (a reversal
                    # fraction from fewer says nothing), reversing direction as often as the EDS's noise test
                    # asks. A channel without noise that followed a transient (a load change, a fault
                    # elsewhere) changed for a while without being live, then holds at its resolution
                    # (measured: a noise-free turbine-outlet thermocouple, 1 K resolution, 7 changes of which 3
                    # reversals while it rose 8 K after a speed pickup's gain: called frozen without this)
                    hist = v[(t >= t[a] - fst["frozen_history_windows"] * window) & (t < t[a])]
                    dh = np.diff(hist[np.isfinite(hist)])
                    nz = dh[dh != 0]
                    live = nz.size >= 10 and (np.count_nonzero(nz[1:] * nz[:-1] < 0)
                                             >= cfg.noise_flip_fraction * (nz.size - 1))
                    if live and dh.size >= fst["frozen_history_min_samples"]:
                        p_same = (np.count_nonzero(dh == 0) + 1.0) / (dh.size + 2.0)
                        noisy = (b - a) * math.log(p_same) < math.log(fst["frozen_run_probability"])
            if noisy or moved > max(cfg.frozen_reference_change, 3.0 * res_step / abs(val)):
                out.append({"time": float(t[a]), "end": float(t[b]), "signal": sig, "classification": "sensor_failure",
                            "kind": "frozen", "value": val, "reference_moved": moved,
                            "criterion": "constant after noise" if noisy else "constant while the reference moved"})
    return out


def discrepancy_findings(aligned: AlignedLog) -> list[dict]:
    """The governor speed pickup failed against the vote of the independent pickups, as the ECS judges it.

    When the log carries both independent pickups (``backup_speed``, ``generator_speed``; tagmap
    ``PICKUPS``) and they agree within ``[speed_pickups] agree_tolerance`` of the rated speed, their
    mean is the vote; ``engine_speed`` more than ``[speed_validation] discrepancy`` of the rated speed
    from it on ``discrepancy_min_samples`` consecutive grid points (data/logs.toml) and over at least
    ``discrepancy_time`` is a failed sensor (kind ``discrepancy``): no correction factor (online the ECS
    then runs on the vote). Returns entries of the frozen-check form (``time``, ``end``, ``signal``,
    ``classification``, ``kind``, ``value``, ``criterion``).
    """
    from ..control.protection_config import load_protection_config

    vals = aligned.values
    if not all(k in vals for k in ("engine_speed", "backup_speed", "generator_speed")):
        return []
    cfg = load_protection_config()
    sv = cfg["speed_validation"]
    rated = float(sv["rated"])
    agree = float(cfg["speed_pickups"]["agree_tolerance"]) * rated
    n_min = max(int(log_settings()["eds"]["discrepancy_min_samples"]),
                int(math.ceil(float(sv["discrepancy_time"]) / aligned.interval)))
    n, b, g = (np.asarray(vals[k], float) for k in ("engine_speed", "backup_speed", "generator_speed"))
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(n) & np.isfinite(b) & np.isfinite(g) & (np.abs(b - g) <= agree)
        vote = 0.5 * (b + g)
        # a reading outside the transmitter range is the EDS's out-of-range failure (a wire break, a wrong unit)
        lo, hi = SIGNALS["engine_speed"].range
        bad = ok & (n >= lo) & (n <= hi) & (np.abs(n - vote) > float(sv["discrepancy"]) * rated)
    out: list[dict] = []
    i = 0
    t = aligned.time
    while i < bad.size:
        if not bad[i]:
            i += 1
            continue
        j = i
        while j + 1 < bad.size and bad[j + 1]:
            j += 1
        if j - i + 1 >= n_min:
            dev = float(np.median((n[i:j + 1] - vote[i:j + 1]) / vote[i:j + 1]))
            out.append({"time": float(t[i + n_min - 1]), "end": float(t[j]), "signal": "engine_speed",
                        "classification": "sensor_failure", "kind": "discrepancy", "value": float(np.median(n[i:j + 1])),
                        "deviation": dev,
                        "criterion": f"{dev:+.1%} from the vote of the independent pickups (limit "
                                     f"{float(sv['discrepancy']):.0%} of the rated speed) on {j - i + 1} samples"})
            break  # latched, as the ECS's failure is
        i = j + 1
    return out


def _proposal(eds, ref_model, sensor: str, ev: dict, cond: dict, window: list[dict], aligned: AlignedLog) -> dict:
    """A proposed CF with its standard uncertainty (k = 1) and the components."""
    cf = float(ev.get("factor", math.nan))
    det = next((d for d in reversed(eds.detections) if d.get("signal") == sensor and "key_parameter" in d), {})
    key = det.get("key_parameter", sensor)
    mode = int(round(cond.get("mode", 1)))
    eff = eds.knowledge.effects.get((sensor, mode))
    corr = eff.correction if eff is not None else "direct"
    k = eds.load_exponent if corr == "governor_power" else 1.0
    # the reference's own error at this point: its measured off-grid error bound (the normal band of the key
    # parameter, data/eds.toml, 1.2 x the largest error found) as a uniform distribution; for a model trained
    # from a log, its held-out error per window (coverage.json; cautious: it holds one window's noise too)
    normal = eds.config.zone_overrides.get(key, (eds.config.normal, eds.config.warning))[0]
    cov = getattr(ref_model, "coverage", None)
    if cov:
        he_key = cov.get("heldout", {}).get(str(mode), {}).get(key, {})
        he = he_key.get("window_max_abs_pct", he_key.get("max_abs_pct"))
        if he is not None:
            normal = float(he) / 100.0
    u_model = normal / math.sqrt(3.0)
    try:
        vals, std = ref_model.predict_one(cond)
        u_pred = abs(float(std.get(key, 0.0)) / float(vals[key])) if vals.get(key) else 0.0
    except Exception:
        u_pred = 0.0
    xs = np.array([w.get(key, math.nan) for w in window], float)
    xs = xs[np.isfinite(xs)]
    u_noise = float(xs.std(ddof=1) / math.sqrt(xs.size) / abs(xs.mean())) if xs.size > 2 and xs.mean() else 0.0
    rel = math.sqrt(u_model**2 + u_pred**2 + u_noise**2) / k
    return {"time": float(ev["time"]), "time_utc": _utc(aligned, float(ev["time"])), "signal": sensor, "factor": cf,
            "key_parameter": key, "correction": corr, "u_model": u_model / k, "u_predictive": u_pred / k,
            "u_noise": u_noise / k, "u_relative": rel}


def _findings(res: dict, eds, aligned: AlignedLog) -> list[dict]:
    """One finding per (signal, classification): first and last time, CF with uncertainty, verdict."""
    label = eds.knowledge.label
    found: dict[tuple, dict] = {}
    order = []
    frozen = res.get("frozen", [])
    withheld = []
    for d in frozen:
        key = (d["signal"], "sensor_failure")
        if key in found:  # one failure per sensor (frozen and discrepancy: the first)
            continue
        found[key] = {"signal": d["signal"], "classification": "sensor_failure", "first_time": d["time"],
                      "last_time": d["end"], "detections": 1, "kind": d.get("kind", "frozen"), "value": d["value"],
                      "deviation": d.get("deviation"), "criterion": d.get("criterion")}
        order.append(key)
    def frozen_at(sig, t):
        return any(f["signal"] == sig and f["time"] <= t <= f["end"] + eds.config.steady_window for f in frozen)
    for d in eds.detections:
        if d["signal"] in res.get("not_logged", ()):
            continue
        if d["classification"] == "sensor_abnormality" and frozen_at(d["signal"], float(d["time"])):
            continue
        key = (d["signal"], d["classification"])
        f = found.get(key)
        if f is None:
            f = {"signal": d["signal"], "classification": d["classification"], "first_time": float(d["time"]),
                 "last_time": float(d["time"]), "detections": 0, "deviation": d.get("deviation"),
                 "estimated_error": d.get("estimated_error"), "key_parameter": d.get("key_parameter"),
                 "kind": d.get("kind")}
            found[key] = f
            order.append(key)
        f["last_time"] = float(d["time"])
        f["detections"] += 1
    flat = set()
    for p in res["proposals"]:
        if frozen_at(p["signal"], p["time"]):
            withheld.append(p)
            continue
        if p.get("flat"):
            key = (p["signal"], "sensor_abnormality")
            f = found.setdefault(key, {"signal": p["signal"], "classification": "sensor_abnormality",
                                       "first_time": p["time"], "last_time": p["time"], "detections": 0})
            if key not in order:
                order.append(key)
            f["kind"] = "flat"
            f["flat_windows"] = f.get("flat_windows", 0) + 1
            flat.add(p["signal"])
            continue
        key = (p["signal"], "sensor_abnormality")
        f = found.setdefault(key, {"signal": p["signal"], "classification": "sensor_abnormality",
                                   "first_time": p["time"], "last_time": p["time"], "detections": 0})
        if key not in order:
            order.append(key)
        f.setdefault("proposals", []).append(p)
        f["last_time"] = max(f["last_time"], p["time"])
    out = []
    for key in order:
        f = found[key]
        ps = f.pop("proposals", [])
        sig, cls = key
        lab = label(sig) if sig in SIGNALS else sig.replace("_", " ")
        if ps:
            cfs = np.array([p["factor"] for p in ps])
            if all(p.get("virtual") for p in ps):  # successive refinements of a virtually applied factor
                cf = float(np.prod(cfs))
                u_rep = 0.0
                f["applied_virtually"] = True
            else:  # the same uncorrected reading judged again: repeated estimates of one factor
                cf = float(np.median(cfs))
                u_rep = float(cfs.std(ddof=1)) if cfs.size > 1 else 0.0
            u = math.hypot(cf * max(p["u_relative"] for p in ps), u_rep)
            f["proposed_cf"] = cf
            f["cf_uncertainty"] = u
            f["cf_first"] = float(cfs[0])
            f["proposals"] = len(ps)
            f["cf_components"] = {"model": ps[0]["u_model"], "predictive": ps[0]["u_predictive"],
                                  "noise": ps[0]["u_noise"], "repeatability": u_rep / cf if cf else math.nan}
            err = 1.0 / cf - 1.0
            f["verdict"] = (f"{lab} reads {err * 100:+.2f} % ({'high' if err > 0 else 'low'}) from "
                            f"{_utc(aligned, f['first_time'])}: a correction factor of {cf:.4f} +- {u:.4f} "
                            "(standard uncertainty) would correct it; offline this is a finding, not an action"
                            + ("; the sensor feeds no controller, so the rest of the log was judged with the factor "
                               "applied to its reading" if f.get("applied_virtually") else "")
                            + f": {eds.knowledge.maintenance(sig)}")
        elif cls == "sensor_failure":
            extra = ""
            if any(p["signal"] == sig for p in withheld):
                extra = " (a correction factor the EDS computed while it was frozen is withheld)"
            why = f": {f['criterion']}" if f.get("criterion") and f.get("kind") == "discrepancy" else ""
            f["verdict"] = (f"{lab}: sensor failure ({f.get('kind')}{why}) from {_utc(aligned, f['first_time'])}: "
                            f"excluded from the diagnosis; no correction factor{extra}; {eds.knowledge.maintenance(sig)}")
        elif cls == "mechanical_failure":
            f["verdict"] = "engine: every active parameter deviates: mechanical failure likely; no sensor correction"
        elif cls == "actuator_fault":
            f["verdict"] = f"{lab} does not follow its command: actuator fault"
        else:
            e = f.get("estimated_error")
            how = f" by about {e * 100:+.1f} %" if isinstance(e, float) and math.isfinite(e) else ""
            if sig in flat:
                f["verdict"] = (f"{lab} suspected{how} from {_utc(aligned, f['first_time'])}: its readings did not "
                                "change at all over the judgement window (flat: possibly frozen; averaged data cannot "
                                "tell a stuck transmitter from a biased one), so no correction factor is proposed: "
                                f"{eds.knowledge.maintenance(sig)}")
            else:
                f["verdict"] = (f"{lab} suspected{how} from {_utc(aligned, f['first_time'])}; no correction factor "
                                "could be established from the log (it needs an on-engine check or a settled key "
                                f"parameter): {eds.knowledge.maintenance(sig)}")
        f["onset_time"] = _onset(res, aligned, f)
        f["onset_utc"] = _utc(aligned, f["onset_time"])
        f["verdict"] = f["verdict"].replace(f"from {_utc(aligned, f['first_time'])}", f"since {f['onset_utc']}")
        f["first_time_utc"] = _utc(aligned, f["first_time"])
        f["last_time_utc"] = _utc(aligned, f["last_time"])
        out.append(f)
    return out


def _onset(res: dict, aligned: AlignedLog, f: dict) -> float:
    """Since when: walking back from the first judgement, the first grid time of the unbroken stretch in
    which the key parameter was outside its normal band (the EDS judges only after a full steady window)."""
    mon = res["monitored"]
    key = f.get("key_parameter") or f["signal"]
    if f["classification"] != "sensor_abnormality" or key not in mon:
        return f["first_time"]
    j = mon.index(key)
    z = res["zone"][:, j]
    i = int(np.searchsorted(aligned.time, f["first_time"] - 1e-9))
    i = min(i, z.size - 1)
    while i > 0 and z[i - 1] > 0 and not res["gap_mask"][i - 1]:
        i -= 1
    return float(aligned.time[i])


def _clean(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        return _clean(x.item())
    return x


def _summary(res, eds, aligned: AlignedLog, m: TagMap, raw, log: Path, notes, not_logged, cov, ref_model) -> dict:
    findings = _findings(res, eds, aligned)
    steady = res["steady"]
    n = len(aligned)
    detections = []
    for d in sorted([*eds.detections, *res.get("frozen", [])], key=lambda d: d["time"]):
        if d["signal"] in not_logged:
            continue
        dd = dict(d)
        dd["time_utc"] = _utc(aligned, float(d["time"]))
        f = next((f for f in findings if f["signal"] == d["signal"] and f["classification"] == d["classification"]), None)
        dd["verdict"] = f["verdict"] if f else ""
        detections.append(dd)
    corrections = [{"signal": f["signal"], "factor": f["proposed_cf"], "uncertainty": f["cf_uncertainty"],
                    "time": f["first_time"], "time_utc": f["first_time_utc"], "proposals": f["proposals"],
                    "applied": False} for f in findings if "proposed_cf" in f]
    cov_events = [e for e in res["events"] if e.get("kind") == "coverage"]
    modes = {}
    if "mode" in aligned.values:
        mv = aligned.values["mode"]
        for code, name in MODE_NAMES.items():
            modes[name] = float(np.mean(mv == code))
    return _clean({
        "log": str(log), "format": raw.format, "rows": raw.rows, "tagmap": m.where,
        "grid": {"interval_s": aligned.interval, "points": n, "start_utc": _utc(aligned, 0.0),
                 "end_utc": _utc(aligned, float(aligned.time[-1])) if n else None, "statistic": aligned.statistic,
                 "gaps": res["gaps"], "gap_fraction": float(res["gap_mask"].mean()) if n else 0.0},
        "reference": {"model": getattr(getattr(ref_model, "model", ref_model), "training", {}).get("source", "default"),
                      "coverage": cov, "outside_coverage_events": len(cov_events)},
        "checks": notes,
        "not_logged": not_logged,
        "steady_fraction": float(steady.mean()) if n else 0.0,
        "mode_fraction": modes,
        "quality": aligned.quality,
        "constants": {k: {"value": c.value, "unit": SIGNALS[k].unit if k in SIGNALS else "-", "source": c.source}
                      for k, c in m.constants.items()},
        "findings": findings,
        "detections": detections,
        "corrections": corrections,
        "note": "offline diagnosis: proposed correction factors are findings, never applied to the engine or the log",
        "judged": bool(steady.any()),
        "no_steady_window": None if steady.any() else (
            f"no steady window of {notes['steady_window_s']:g} s in the log (demand unchanged, steady keys within "
            "their spread, no gap, a reference available): nothing could be judged"),
        "messages": [{"time": e["time"], "severity": e["severity"], "text": e["message"]} for e in res["events"]
                     if e.get("severity") in ("warning", "alarm")],
    })


def _atomic_json(path: Path, doc) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, allow_nan=False), encoding="utf-8")
    os.replace(tmp, path)


def _write(out: Path, res, summary, aligned: AlignedLog) -> None:
    with open(out / "events.jsonl", "w", encoding="utf-8") as fh:
        for ev in res["events"]:
            e = {"time": ev.get("time"), "time_utc": _utc(aligned, float(ev["time"])), **ev}
            fh.write(json.dumps(_clean(e), allow_nan=False) + "\n")
    _atomic_json(out / "summary.json", summary)
    cols = {"time": aligned.time, "time_utc": aligned.utc()}
    for k, v in aligned.values.items():
        cols[k] = v
    for j, p in enumerate(res["monitored"]):
        cols[f"{p}_reference"] = res["ref"][:, j]
        cols[f"{p}_zone"] = res["zone"][:, j]
    cols["steady"] = res["steady"]
    cols["gap"] = res["gap_mask"]
    pd.DataFrame(cols).to_parquet(out / "timeseries.parquet", index=False)


def _figures(out: Path, res, summary, aligned: AlignedLog, eds) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    mon = res["monitored"]
    t = aligned.time / 60.0
    for i, f in enumerate(summary["findings"], 1):
        sig = f["signal"]
        shown = [s for s in dict.fromkeys([sig, f.get("key_parameter") or sig]) if s in aligned.values]
        if not shown:
            continue
        fig, axes = plt.subplots(len(shown), 1, figsize=(9, 3.2 * len(shown)), sharex=True, squeeze=False)
        for ax, s in zip(axes[:, 0], shown):
            ax.plot(t, aligned.values[s], lw=1.0, label=f"{s} (log)")
            if s in mon:
                j = mon.index(s)
                r = res["ref"][:, j]
                nb = eds.config.zone_overrides.get(s, (eds.config.normal, eds.config.warning))[0]
                ax.plot(t, r, "k--", lw=0.8, label="DD reference")
                ax.fill_between(t, r * (1 - nb), r * (1 + nb), color="0.8", alpha=0.6, label=f"normal band +-{nb:.1%}")
            ax.axvspan(f["first_time"] / 60.0, max(f["last_time"], f["first_time"] + aligned.interval) / 60.0,
                       color="tab:red", alpha=0.12, label="finding")
            ax.set_ylabel(f"{s} [{SIGNALS[s].unit}]" if s in SIGNALS else s)
            ax.legend(loc="best", fontsize=7)
        axes[-1, 0].set_xlabel(f"time [min] from {summary['grid']['start_utc']}")
        fig.suptitle(_wrap(f.get("verdict", "")), fontsize=8)
        fig.tight_layout()
        name = f"finding-{i}-{sig}.png"
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        files.append(name)
    return files


def _wrap(text: str, width: int = 120) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width)[:4])
