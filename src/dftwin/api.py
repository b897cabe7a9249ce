"""The notebook-level API: one import, validated inputs, results with units.

The functions here wrap the twin, the scenario checker and the UDS loop for
interactive use; they add no model of their own::

    import dftwin

    ss = dftwin.steady("gas", [50, 75, 100])          # DataFrame, one row per point
    sc = dftwin.make_scenario(duration=30, mode="gas", load=100,
                         faults=[dict(signal="charge_air_pressure", kind="gain", value=0.9, start=5)])
    res = dftwin.run(sc)                                # diagnostics on: the default DD model
    df = res.to_pandas()                                # df.attrs["units"]["engine_speed"] == "rpm"
    res.events                                          # DataFrame of every event
    res.plot()                                          # the case figure (matplotlib Figure)
    dftwin.steady("gas", 100, engine="6L50DF")          # any engine: a shipped name or a data set folder

Every input goes through the same checks as the files: a :class:`Scenario`
built in Python is re-validated through :func:`dftwin.scenario.scenario_from_dict`,
so a fault on a misspelt signal raises :class:`dftwin.errors.ScenarioError`
naming the field and the allowed values, exactly as ``dftwin simulate`` does
for a file.

With the diagnostics on (a scenario's ``[uds] enabled``, the default) and no
``model`` given, :func:`run` loads the default DD model
(:func:`dftwin.ddmodel.default.load_default_model`); it never runs silently
without diagnostics.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np

from .errors import DftwinInputError
from .operating_point import OperatingPoint
from .scenario import Scenario, load_scenario, scenario_from_dict
from .signals import MONITORED, SIGNALS

#: The load models of the twin (:class:`dftwin.twin.EngineTwin`).
LoadModelName = Literal["constant_torque", "propeller"]

__all__ = ["Result", "load_model", "run", "run_case", "make_scenario", "steady", "units_of"]

#: Loop columns that share the unit of a signal of ``data/signals.toml`` (column -> signal).
SHARED_UNITS: dict[str, str] = {
    "load_demanded": "load",        # demanded load [% of MCR]
    "load_applied": "load",         # load the twin applies [% of MCR]
    "backup_speed": "engine_speed",  # second speed pickup [rpm]
    "generator_speed": "engine_speed",  # speed from the generator frequency [rpm]
}

#: Suffixes of derived views of a signal, beside those of the recorder (``_measured`` ...).
EXTRA_VIEW_SUFFIXES: tuple[str, ...] = ("_expected",)

#: Columns of :attr:`Result.events`, in this order (other keys of an event follow).
EVENT_COLUMNS: tuple[str, ...] = ("time", "source", "kind", "signal", "severity", "message")


def units_of(columns: Iterable[str]) -> dict[str, str]:
    """Unit of each column that names a signal (or a view of one).

    Parameters
    ----------
    columns : iterable of str
        Column names: signals of ``data/signals.toml``, optionally with a
        ``_measured``, ``_corrected``, ``_reference`` or ``_expected`` suffix,
        a loop column of :data:`SHARED_UNITS`, or ``time``.

    Returns
    -------
    dict of str to str
        ``{column: unit}``; ``mode`` is ``"-"`` (1 diesel, 2 gas); columns
        that are not signals are left out.

    Examples
    --------
    >>> units_of(["time", "engine_speed", "charge_air_pressure_measured", "mode"])
    {'time': 's', 'engine_speed': 'rpm', 'charge_air_pressure_measured': 'bar', 'mode': '-'}
    """
    from .uds.recorder import column_unit

    out: dict[str, str] = {}
    for c in columns:
        u = "-" if c == "mode" else column_unit(c)
        if u is None and c in SHARED_UNITS:
            u = column_unit(SHARED_UNITS[c])
        if u is None:
            for suffix in EXTRA_VIEW_SUFFIXES:
                if c.endswith(suffix):
                    u = column_unit(c[: -len(suffix)])
        if u is not None:
            out[c] = u
    return out


def _with_units(df, extra: Mapping[str, str] | None = None):
    units = units_of([df.index.name or "", *df.columns])
    if extra:
        units.update(extra)
    df.attrs["units"] = units
    return df


# --------------------------------------------------------------------------- steady state


def _points(mode_or_points, load, conditions: Mapping[str, float]) -> list[OperatingPoint]:
    if isinstance(mode_or_points, OperatingPoint):
        if load is not None or conditions:
            raise DftwinInputError("steady: give either OperatingPoint objects or mode, load and conditions, not both")
        return [mode_or_points]
    if not isinstance(mode_or_points, str) and isinstance(mode_or_points, Sequence) \
            and all(isinstance(p, OperatingPoint) for p in mode_or_points):
        if load is not None or conditions:
            raise DftwinInputError("steady: give either OperatingPoint objects or mode, load and conditions, not both")
        if not mode_or_points:
            raise DftwinInputError("steady: no operating point given")
        return list(mode_or_points)
    if load is None:
        raise DftwinInputError("steady: load: missing; allowed: a number or a list of numbers, 0 to 110 % of MCR")
    loads = [load] if np.ndim(load) == 0 else list(load)
    if not loads:
        raise DftwinInputError("steady: load: an empty list; allowed: a number or a list of numbers, 0 to 110 % of MCR")
    allowed = [n for n, s in SIGNALS.items() if s.kind == "condition" and n not in ("mode", "load")]
    for k in conditions:
        if k not in allowed:
            raise DftwinInputError(f"steady: {k}: not an operating condition; allowed: {', '.join(allowed)}")
    return [OperatingPoint(mode_or_points, x, **conditions) for x in loads]


def steady(mode_or_points: str | OperatingPoint | Sequence[OperatingPoint], load: float | Sequence[float] | None = None,
           *, tolerance: float = 2e-6, engine=None, load_model: str | None = None, **conditions: float):
    """Settled twin at one or more operating points, as a DataFrame with units.

    The values the transient model reaches (:func:`dftwin.twin.steady_state`),
    all points run as one batch.

    Parameters
    ----------
    mode_or_points : str, OperatingPoint or sequence of OperatingPoint
        ``"diesel"`` or ``"gas"`` (then give ``load``), or ready operating points.
    load : float or sequence of float, optional
        Demanded load [% of MCR], 0 to 110; one row per value.
    tolerance : float
        Relative change of every monitored output over 2 s below which a
        point counts as settled [-] (the twin's own settle criterion).
    engine : str, path or EngineDataSet, optional
        The engine (:mod:`dftwin.engines`): a shipped name (``"9L50DF"``, the default, or
        ``"6L50DF"``, case-insensitive) or a data set folder; None: the engine in force
        (``$DFTWIN_ENGINE`` or 9L50DF).
    load_model : str, optional
        ``"constant_torque"`` or ``"propeller"``; None: the engine data set's.
    **conditions : float
        The other Table 2 conditions (``ambient_temperature`` [K],
        ``air_cooler_coolant_temperature`` [K], ``gvu_gas_pressure`` [bar],
        ``diesel_lhv`` [MJ/kg], ``gas_lhv`` [MJ/kg]); defaults of
        ``data/signals.toml``.

    Returns
    -------
    pandas.DataFrame
        One row per point: ``mode``, ``load`` [%], the monitored parameters,
        ``engine_speed`` and the energy terms, and ``converged`` (this point's
        own check: its outputs changed by less than ``tolerance`` over the last
        2 s). Units in ``df.attrs["units"]``.

    Raises
    ------
    dftwin.errors.OperatingPointError
        A mode, load or condition outside its allowed range (before any work).
    """
    import pandas as pd

    from .twin import EngineTwin
    from .uds.warm_start import warm_start

    from .engines import using

    points = _points(mode_or_points, load, conditions)
    with using(engine) as eng:
        twin = EngineTwin(points, load_model=cast(LoadModelName, load_model or eng.load_model))
        warm_start(twin)
        twin.settle(tolerance=tolerance)
    keys = [*MONITORED, "engine_speed"]

    def now() -> np.ndarray:
        return np.array([np.asarray(twin.outputs[k], dtype=float).reshape(-1) for k in keys])

    before = now()
    twin.run(2.0)
    after = now()
    change = np.abs(after - before) / np.maximum(np.abs(after), 1.0)
    converged = np.all(change < tolerance, axis=0)
    out = {k: np.atleast_1d(np.asarray(v, dtype=float)).copy() for k, v in twin.outputs.items()}
    frame = pd.DataFrame({"mode": [p.mode for p in points], "load": [p.load for p in points]})
    for k, v in out.items():
        if k not in frame and v.shape == (len(points),):
            frame[k] = v
    frame["converged"] = converged
    return _with_units(frame, {"load": "%", "mode": "-", "converged": "-"})


# --------------------------------------------------------------------------- scenarios


def make_scenario(source: Scenario | Mapping[str, Any] | str | os.PathLike | None = None, *, duration: float | None = None,
             mode: str | None = None, load: float | None = None, faults: Sequence[Mapping[str, Any]] | None = None,
             load_steps: Sequence[Mapping[str, Any]] | None = None, uds: bool | None = None,
             name: str | None = None, **fields: Any) -> Scenario:
    """A validated scenario from a file, a built-in case, a mapping or keywords.

    Parameters
    ----------
    source : Scenario, mapping, str or path, optional
        A :class:`Scenario` (re-validated), a mapping of the scenario file's
        shape (``docs/scenarios.md``), a built-in case name (``"U-1"``,
        ``"U-2"``) or the path of a scenario ``.toml`` file. None: build from
        the keywords alone.
    duration : float, optional
        Engine time to simulate [s].
    mode, load : str, float, optional
        ``operating_point.mode`` and ``operating_point.load`` [% of MCR].
    faults, load_steps : sequence of mapping, optional
        ``[[faults]]`` (``signal``, ``kind``, ``value``, ``start`` [s], ``end`` [s])
        and ``[[load_steps]]`` (``time`` [s], ``load`` [%]) entries; they replace
        those of ``source``.
    uds : bool, optional
        ``[uds] enabled``: diagnostics on (True) or faults unopposed (False).
    name : str, optional
        Scenario name.
    **fields
        Any other top-level key (``seed``, ``description``) or operating
        condition (``ambient_temperature`` ...).

    Returns
    -------
    Scenario

    Raises
    ------
    dftwin.errors.ScenarioError
        Any key or value the file checker refuses, with the field path and
        the allowed values.

    Examples
    --------
    >>> sc = make_scenario(duration=20, mode="gas", load=75,
    ...               faults=[{"signal": "charge_air_pressure", "kind": "offset", "value": -0.2, "start": 5}])
    >>> sc.faults[0].signal, sc.operating_point.load
    ('charge_air_pressure', 75.0)
    >>> make_scenario(duration=20, mode="gas", load=75, faults=[{"signal": "engine_sped", "kind": "gain", "value": 1.05}])
    Traceback (most recent call last):
    ...
    dftwin.errors.ScenarioError: <python>: faults[0].signal: "engine_sped" is not a sensor, ... did you mean "engine_speed"? ...
    """
    where = "<python>"
    if source is None:
        d: dict[str, Any] = {}
    elif isinstance(source, Scenario):
        d = source.to_dict()
        where = f"scenario {source.name!r}"
    elif isinstance(source, Mapping):
        d = _deep_copy(source)
    elif isinstance(source, (str, os.PathLike)):
        from .cases import CASES, case_scenario

        if isinstance(source, str) and source.upper() in CASES:
            sc = case_scenario(source)
        else:
            sc = load_scenario(source)
        d = sc.to_dict()
        where = str(sc.source or source)
    else:
        raise DftwinInputError(f"scenario: {type(source).__name__} is not a scenario source; "
                               "allowed: a Scenario, a mapping, a case name (U-1, U-2) or a .toml path")
    op = dict(d.get("operating_point") or {})
    for key in list(fields):
        if key in SIGNALS and SIGNALS[key].kind == "condition":
            op[key] = fields.pop(key)
    if mode is not None:
        op["mode"] = mode
    if load is not None:
        op["load"] = load
    if op:
        d["operating_point"] = op
    if duration is not None:
        d["duration"] = duration
    if faults is not None:
        d["faults"] = [dict(f) for f in faults]
    if load_steps is not None:
        d["load_steps"] = [dict(s) for s in load_steps]
    if uds is not None:
        d["uds"] = {**(d.get("uds") or {}), "enabled": bool(uds)}
    if name is not None:
        d["name"] = name
    d.update(fields)
    if d.get("name") is None:
        d["name"] = "python"
    return scenario_from_dict(d, where)


def _deep_copy(m: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in m.items():
        if isinstance(v, Mapping):
            out[k] = _deep_copy(v)
        elif isinstance(v, list | tuple):
            out[k] = [_deep_copy(x) if isinstance(x, Mapping) else x for x in v]
        else:
            out[k] = v
    return out


# --------------------------------------------------------------------------- runs


def load_model(directory: str | os.PathLike | None = None, *, engine=None):
    """The DD model of the healthy engine: ``directory``, ``$DFTWIN_MODEL`` or the engine's shipped one.

    See :func:`dftwin.ddmodel.default.load_default_model`.

    Parameters
    ----------
    directory : str or path, optional
        A model folder (``dftwin train --out``).
    engine : str, path or EngineDataSet, optional
        The engine (:mod:`dftwin.engines`): a shipped name (``"9L50DF"``, the default, or
        ``"6L50DF"``, case-insensitive) or a data set folder; None: the engine in force
        (``$DFTWIN_ENGINE`` or 9L50DF).

    Raises
    ------
    dftwin.errors.ModelFileError
        ``directory`` holds no model, a corrupt one or one of an unknown version.
    """
    from .ddmodel.default import load_default_model
    from .engines import using

    with using(engine):
        return load_default_model(directory)


@dataclasses.dataclass
class Result:
    """One closed-loop run, for a notebook.

    Attributes
    ----------
    scenario : Scenario
        What ran (validated).
    run : dftwin.uds.simulation.RunResult
        The loop's own result (``summary``, ``events``, ``columns``, ``data``).
    """

    scenario: Scenario
    run: Any

    @property
    def summary(self) -> dict:
        """The content of ``summary.json`` (detections, corrections, final values ...)."""
        return self.run.summary

    @property
    def out_dir(self) -> Path | None:
        """Where the files were written, None for a run kept in memory."""
        return self.run.out_dir

    def to_pandas(self):
        """The time series as a DataFrame indexed by ``time`` [s].

        Returns
        -------
        pandas.DataFrame
            Columns: the monitored parameters and plant signals (true values),
            ``<sensor>_measured`` (after the FOS), ``<sensor>_corrected`` (what
            the ECS receives) and, with diagnostics on, ``<parameter>_reference``
            (the DD model's healthy value). ``df.attrs["units"]`` maps every
            column (and ``time``) to its unit; ``df.attrs["scenario"]`` names the run.
        """
        df = self.run.to_pandas()
        df = _with_units(df)
        df.attrs["scenario"] = self.scenario.name
        return df

    @property
    def events(self):
        """Every event of the run (as ``events.jsonl``) as a DataFrame.

        Columns ``time`` [s], ``source`` (FOS, AMS, ESS, EDS, UDS), ``kind``,
        ``signal``, ``severity``, ``message``, then any other key an event carries.
        """
        import pandas as pd

        rows = list(self.run.events)
        extra = sorted({k for r in rows for k in r} - set(EVENT_COLUMNS))
        frame = pd.DataFrame(rows, columns=[*EVENT_COLUMNS, *extra])
        frame.attrs["units"] = {"time": "s"}
        return frame

    @property
    def corrections(self):
        """The correction factors the EDS applied: ``time`` [s], ``signal``, ``factor`` [-] ..."""
        import pandas as pd

        return pd.DataFrame(self.summary.get("corrections", []))

    @property
    def detections(self):
        """What the EDS detected: ``time`` [s], ``signal``, ``classification`` ..."""
        import pandas as pd

        return pd.DataFrame(self.summary.get("detections", []))

    def plot(self, path: str | os.PathLike | None = None, *, title: str | None = None):
        """The case figure of this run (laid out like the paper's Figs. 10 and 11).

        Parameters
        ----------
        path : str or path, optional
            Also write it there (PNG).
        title : str, optional
            Figure title; default the scenario's description or name.

        Returns
        -------
        matplotlib.figure.Figure
            Displayed inline by Jupyter.
        """
        from .report.case_figure import case_figure

        fig = case_figure(self.run, title=title or self.scenario.description or self.scenario.name)
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path, dpi=110)
        return fig

    def _repr_html_(self) -> str:  # pragma: no cover - display only
        s = self.summary
        n_cf = len(s.get("corrections", []))
        return (f"<b>dftwin run {self.scenario.name}</b>: {self.scenario.duration:g} s, "
                f"{self.scenario.operating_point.mode} mode, {len(self.run.events)} events, {n_cf} corrections")


def _model(model, engine=None):
    """The DD model to use: loaded from a directory, the engine's default one, or checked to predict."""
    if model is None or isinstance(model, (str, os.PathLike)):
        return load_model(model, engine=engine)
    if not callable(getattr(model, "predict_one", None)):
        raise DftwinInputError(f"model: a {type(model).__name__} is not a DD model; allowed: a DDModel (or an object "
                               "with predict_one(conditions) -> (mean, std)), a model directory, or None for the default")
    return model


def _eds_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Keyword arguments of EngineDiagnostics, checked by name before any work."""
    import inspect

    from .eds import EngineDiagnostics

    opts = dict(options or {})
    allowed = [p for p in inspect.signature(EngineDiagnostics.__init__).parameters if p not in ("self", "model")]
    for key in opts:
        if key not in allowed:
            raise DftwinInputError(f"eds_options: {key!r} is not an option of the EDS; allowed: {', '.join(allowed)}")
    return opts


def run(source: Scenario | Mapping[str, Any] | str | os.PathLike, out: str | os.PathLike | None = None, *,
        model=None, force: bool = False, progress: bool | None = None, eds_options: Mapping[str, Any] | None = None,
        engine=None, **changes: Any) -> Result:
    """Run a scenario through the UDS loop (twin + FOS + AMS + ESS + EDS).

    Parameters
    ----------
    source : Scenario, mapping, str or path
        Anything :func:`make_scenario` takes; validated before any work.
    out : str or path, optional
        Output directory (``timeseries.parquet``, ``events.jsonl``,
        ``summary.json``, as ``dftwin simulate --out``); None keeps the run in memory.
    model : DDModel, str or path, optional
        The DD model the diagnostics use, or its directory. None with
        diagnostics on: the default model (:func:`load_model`).
    force : bool
        Overwrite a non-empty ``out``.
    progress : bool or None
        Show a progress bar; None (default, as the command line): only on a
        terminal, so not in a notebook or a test.
    eds_options : mapping, optional
        Keyword arguments of :class:`dftwin.eds.EngineDiagnostics`.
    engine : str, path or EngineDataSet, optional
        The engine (:mod:`dftwin.engines`): a shipped name (``"9L50DF"``, the default, or
        ``"6L50DF"``, case-insensitive) or a data set folder; None: the engine in force
        (``$DFTWIN_ENGINE`` or 9L50DF).
    **changes
        Keywords of :func:`make_scenario` applied on top of ``source``
        (``duration``, ``faults``, ``uds`` ...).

    Returns
    -------
    Result

    Raises
    ------
    dftwin.errors.ScenarioError
        An invalid scenario.
    dftwin.errors.ModelFileError
        ``model`` names a directory without a valid model.
    """
    from .engines import resolve
    from .uds.simulation import run_scenario

    eng = resolve(engine)
    sc = make_scenario(source, **changes)
    opts = _eds_options(eds_options)
    model = _model(model, eng) if sc.uds_enabled else None
    res = run_scenario(sc, out, force=force, model=model, eds_options=opts, show_progress=progress, engine=eng)
    return Result(scenario=sc, run=res)


def run_case(name: str, out: str | os.PathLike | None = None, *, model=None, force: bool = False,
             progress: bool | None = None, engine=None) -> Result:
    """Run the paper's case ``"U-1"`` or ``"U-2"`` and compare with the paper.

    Parameters
    ----------
    name : str
        ``"U-1"`` (diesel mode) or ``"U-2"`` (gas mode).
    out : str or path, optional
        Output directory (as ``dftwin case --out``: the figure too); None keeps
        the run in memory (``Result.plot()`` draws the figure).
    model : DDModel, str or path, optional
        The DD model or its directory; default the shipped model.
    force : bool
        Overwrite a non-empty ``out``.
    progress : bool or None
        Show a progress bar (None: only on a terminal).
    engine : str, path or EngineDataSet, optional
        The engine (:mod:`dftwin.engines`): a shipped name (``"9L50DF"``, the default, or
        ``"6L50DF"``, case-insensitive) or a data set folder; None: the engine in force
        (``$DFTWIN_ENGINE`` or 9L50DF).

    Returns
    -------
    Result
        ``summary["paper_comparison"]``: one row per figure the paper reports
        (``quantity``, ``paper``, ``twin``, ``unit``, ``measured``).
    """
    from .cases import case_scenario, paper_comparison
    from .cases import run_case as _run_case

    from .engines import using

    sc = case_scenario(name)
    with using(engine) as eng:
        model = _model(model, eng)
        if out is not None:
            res = _run_case(name, out, force=force, model=model, show_progress=progress)
        else:
            from .uds.simulation import run_scenario

            res = run_scenario(sc, None, model=model, show_progress=progress, engine=eng)
            res.summary["paper_comparison"] = paper_comparison(name, res)
    return Result(scenario=sc, run=res)
