"""The ``dftwin`` command line.

One error path: every user error (an argument, a file, a path, a permission, a
data file) exits with status 2 and ONE line naming what and where (argument or
file, field, allowed range), checked before any work starts; no traceback. A
command checks its output location first (writable, the right kind, new or
empty, or ``--force``; ``--force`` replaces only the files the command itself
writes) and writes atomically (temporary file in the same folder, then rename),
so a failure leaves nothing half-written behind.

SIGINT (Ctrl-C), SIGTERM and SIGHUP stop a run cleanly: the run record
(summary.json with ``completed: false`` and the reason, the time series so far,
the event log) is written before the exit (status 130, 143, 129).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import stat
import sys
import textwrap
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import DataFileError, DftwinInputError, Interrupted, OutputPathError
from .signals import MONITORED, SIGNALS

#: Widest console line [characters].
WIDTH = 100

#: A real example file (examples/ in the source tree), named in the help.
EXAMPLE_SCENARIO = "examples/sensor_gain_speed_diesel.toml"

#: Brake power below this fraction of MCR counts as zero power: quantities per kWh
#: (bsfc, bsec, nox, co2) and the brake efficiency are not defined there [fraction].
ZERO_POWER_FRACTION = 1e-3

DESCRIPTION = """\
dftwin: a dual-fuel engine digital twin with sensor diagnostics (the Unified Digital System of \
Stoumpos & Theotokatos), for the Wärtsilä 9L50DF of the paper (the default) or any engine given \
as a data set (--engine NAME|DIR on every command; shipped: 9L50DF, 6L50DF).

Signals use one vocabulary (SIGNALS.md): pressures absolute in bar, temperatures in K, speeds in \
rpm. Run `dftwin COMMAND --help` for each command, with examples.
"""

EPILOG = f"""\
typical use:
  dftwin case U-2 --out runs/U-2         the paper's gas-mode case study with the UDS
  dftwin steady --mode gas --load 75     the settled twin at one operating point
  dftwin validate                        twin against the reference data, per mode and load
  dftwin case U-1 --engine 6L50DF --out runs/6l   the same case on another engine (a data set)
  dftwin simulate {EXAMPLE_SCENARIO} --out runs/speed
                                         your own scenario (examples/ has one per fault kind)
  dftwin doe --out doe.parquet           the paper's Table 2 design of experiments
  dftwin train doe.parquet --out model   train the data-driven model of the healthy engine
  dftwin predict --mode gas --load 80    what a healthy engine does there
  dftwin campaign --runs 40 --out runs/campaign   a scored fault campaign
  dftwin diagnose runs/u2/log.csv --tags runs/u2/tags.toml --out runs/u2-diag
                                         diagnose a recorded engine log (simulate --log csv)

Errors in arguments or files end with exit status 2 and one line saying what is wrong and \
what is allowed. Ctrl-C or SIGTERM during a run still writes its record (completed: false).
"""


class _Formatter(argparse.HelpFormatter):
    """Fills ordinary paragraphs to the terminal width; keeps indented lines (examples) as written."""

    def __init__(self, prog, indent_increment=2, max_help_position=32, width=None):
        if width is None:
            try:
                width = min(os.get_terminal_size().columns, WIDTH) - 2
            except OSError:
                width = WIDTH - 2
        super().__init__(prog, indent_increment, max_help_position, width)

    def _fill_text(self, text, width, indent):
        out = []
        for para in text.strip("\n").split("\n\n"):
            lines = para.split("\n")
            if any(line.startswith(" ") for line in lines[1:]) or lines[0].startswith(" "):
                out.append("\n".join(indent + line for line in lines))
            else:
                out.append(textwrap.fill(" ".join(line.strip() for line in lines), width,
                                         initial_indent=indent, subsequent_indent=indent))
        return "\n\n".join(out) + "\n"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ---------------------------------------------------------------- argument types
def _int_range(lo: int, hi: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; allowed: {what} {lo} to {hi}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is outside {lo} to {hi}; allowed: {what} {lo} to {hi}")
        return v

    parse.__name__ = "int"
    return parse


def _float_range(lo: float, hi: float, what: str, unit: str = "") -> Callable[[str], float]:
    u = f" {unit}" if unit else ""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed: {what} {lo:g} to {hi:g}{u}") from None
        if not math.isfinite(v) or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text} is outside {lo:g} to {hi:g}{u}; allowed: {what} {lo:g} to {hi:g}{u}")
        return v

    parse.__name__ = "float"
    return parse


def _finite_float(what: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed: {what}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number; allowed: {what}")
        return v

    parse.__name__ = "float"
    return parse


def _path_arg(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path; allowed: a file or folder name")
    if "\x00" in text:
        raise argparse.ArgumentTypeError("path holds a NUL character; allowed: an ordinary file or folder name")
    return text


_path_arg.__name__ = "path"


def _engine_arg(text: str):
    """``--engine``: a shipped engine name (case-insensitive) or a data set folder (dftwin.engines)."""
    from .engines import resolve

    try:
        return resolve(text)
    except DftwinInputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("engine: ")) from None


_engine_arg.__name__ = "engine"


def _add_engine_option(parser: argparse.ArgumentParser) -> None:
    """``--engine`` on every command (every parser that runs something), one help text."""
    from .engines import DEFAULT

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for action in subs:
        for child in dict.fromkeys(action.choices.values()):
            _add_engine_option(child)
    if parser.get_default("func") is not None and "--engine" not in parser._option_string_actions:
        parser.add_argument("--engine", type=_engine_arg, default=None, metavar="NAME|DIR",
                            help=f"engine data set: a shipped engine (9L50DF, 6L50DF; default {DEFAULT}, or "
                                 "$DFTWIN_ENGINE) or a folder holding dataset.toml")

_SEED = _int_range(0, 2**32 - 1, "a seed")


def _input_file(path: str, what: str, error: type[DftwinInputError] = DataFileError) -> Path:
    """Refuse a missing, non-regular or unreadable input file before reading it."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise error(f"{path}: no such file; allowed: {what}") from None
    except OSError as e:
        raise error(f"{path}: cannot read ({e.strerror or e}); allowed: {what}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: is a folder; allowed: {what}")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: not a regular file (a device, pipe or socket); allowed: {what}")
    if not os.access(p, os.R_OK):
        raise error(f"{path}: not readable (permission denied); allowed: {what}")
    return p


# ---------------------------------------------------------------- console formatting
def _num(v, sig: int = 4, strip: bool = False) -> str:
    """``v`` with ``sig`` significant digits, plain notation from 1e-3 to 1e6; ``n/a`` for None/NaN.

    ``strip`` drops trailing zeros (2.100 -> 2.1), for band limits."""
    if v is None:
        return "n/a"
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not math.isfinite(v):
        return "n/a"
    if v == 0.0:
        return "0"
    a = abs(v)
    if 1e-3 <= a < 1e6:
        decimals = max(0, sig - 1 - math.floor(math.log10(a)))
        s = f"{v:.{decimals}f}"
        if strip and "." in s:
            s = s.rstrip("0").rstrip(".")
        return "0" if float(s) == 0.0 else s
    return f"{v:.{sig - 1}e}"


def _wrap(text: str, indent: str, width: int = WIDTH) -> str:
    return textwrap.fill(text, width, initial_indent=indent, subsequent_indent=indent + "    ")


def _json_number(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _rated_power() -> float:
    from .validation import load_reference

    return float(load_reference()["engine"]["rated_power"])  # kW at MCR, paper Table 1


def _per_kwh(name: str) -> bool:
    return "/kWh" in SIGNALS[name].unit or name == "brake_efficiency"


#: Monitored parameters that cannot be negative (emissions, consumptions, flows, absolute pressures, speeds).
_NON_NEGATIVE_UNITS = ("g/kWh", "kJ/kWh", "kg/s", "bar", "rpm", "ms")


def _impossible(name: str, v: float, ambient: float) -> str | None:
    """Why value ``v`` of ``name`` is physically impossible (None: it is not).

    ``ambient`` [K] is the lowest temperature of the surroundings (the lower of the ambient
    air and the charge-air cooler coolant): no engine temperature can be below it."""
    if not math.isfinite(v):
        return None
    unit = SIGNALS[name].unit
    if unit in _NON_NEGATIVE_UNITS and v < 0:
        return f"{name} {v:.3g} {unit} is negative"
    if name in ("brake_efficiency", "lambda") and v < 0:
        return f"{name} {v:.3g} {unit} is negative"
    if unit == "K" and v < ambient - 1.0:
        return f"{name} {v:.4g} K is below the ambient and coolant temperatures ({ambient:g} K)"
    return None


# ---------------------------------------------------------------- signals
def _install_signal_handlers() -> dict:
    """SIGTERM and SIGHUP stop a run like Ctrl-C does (the record is written), not abruptly.

    Returns the previous handlers, for :func:`main` to put back when it returns (so that
    calling ``main`` in a process, e.g. a test, leaves that process's signals as they were).
    """

    def handler(signum, frame):
        raise Interrupted(signal.Signals(signum).name)

    old = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None:
            try:
                old[sig] = signal.signal(sig, handler)
            except (ValueError, OSError, TypeError):  # not the main thread
                pass
    return old


def _restore_signal_handlers(old: dict) -> None:
    for sig, h in old.items():
        try:
            signal.signal(sig, h if h is not None else signal.SIG_DFL)
        except (ValueError, OSError, TypeError):
            pass


def _one_line_warnings() -> None:
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"dftwin: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


# ---------------------------------------------------------------- conditions
def _add_conditions(p: argparse.ArgumentParser, required_mode: bool = True) -> None:
    p.add_argument("--mode", required=required_mode, choices=["diesel", "gas"], help="fuel mode")
    # ranges are checked by OperatingPoint (one message naming the field and its range)
    p.add_argument("--load", required=True, type=float,
                   help="demanded load [%% of MCR], 0 to 110")
    for name, flag in (
        ("ambient_temperature", "--ambient-temperature"),
        ("air_cooler_coolant_temperature", "--air-cooler-coolant-temperature"),
        ("gvu_gas_pressure", "--gvu-gas-pressure"),
        ("diesel_lhv", "--diesel-lhv"),
        ("gas_lhv", "--gas-lhv"),
    ):
        s = SIGNALS[name]
        lo, hi = s.range
        p.add_argument(flag, dest=name, type=float, default=s.default,
                       help=f"{s.description} [{s.unit}], {lo:g} to {hi:g}; default {s.default:g}")


def _operating_point(args):
    from .operating_point import OperatingPoint

    return OperatingPoint(
        mode=args.mode, load=args.load, ambient_temperature=args.ambient_temperature,
        air_cooler_coolant_temperature=args.air_cooler_coolant_temperature,
        gvu_gas_pressure=args.gvu_gas_pressure, diesel_lhv=args.diesel_lhv, gas_lhv=args.gas_lhv,
    )


# ---------------------------------------------------------------- steady
def cmd_steady(args) -> int:
    from .engines import active
    from .twin import steady_state

    op = _operating_point(args)
    out = steady_state([op], load_model=args.load_model or active().load_model)
    names = (*MONITORED, "engine_speed")
    values = {k: _json_number(out[k][0]) for k in names}
    notes = []
    p_min = ZERO_POWER_FRACTION * _rated_power()
    bp = values.get("brake_power")
    if bp is not None and bp < p_min:
        undefined = [k for k in names if _per_kwh(k)]
        for k in undefined:
            values[k] = None
        notes.append(f"brake power {_num(bp, 3)} kW is below {ZERO_POWER_FRACTION:.1%} of MCR ({p_min:g} kW): "
                     f"{', '.join(undefined)} (per kWh of work) are not defined at zero power and are given as null")
        if abs(bp) < p_min:
            values["brake_power"] = 0.0
            if values.get("bmep") is not None and abs(values["bmep"]) < 1e-6:
                values["bmep"] = 0.0
    converged = bool(out["converged"][0])
    if not converged:
        notes.append("the closed loop had not fully settled within 240 s of engine time")
    if args.json:
        print(json.dumps({"operating_point": op.to_dict(), "values": values, "converged": converged, "notes": notes}))
        return 0
    print(_wrap(f"Settled closed loop: {op.mode} mode, {op.load:g} % load (ambient {op.ambient_temperature:g} K, "
                f"coolant {op.air_cooler_coolant_temperature:g} K, GVU {op.gvu_gas_pressure:g} bar, diesel LHV "
                f"{op.diesel_lhv:g} MJ/kg, gas LHV {op.gas_lhv:g} MJ/kg)", ""))
    for k in names:
        v = values[k]
        print(f"  {k:<32} {_num(v, 5) if v is not None else 'n/a':>12} {SIGNALS[k].unit}")
    for n in notes:
        print(_wrap(f"note: {n}", ""), file=sys.stderr)
    return 0


# ---------------------------------------------------------------- validate
def format_validation(df) -> str:
    """The validation table in at most :data:`WIDTH` columns: per mode, the twin's value over its
    reference value or band at each load; ``!`` marks a value outside."""
    import numpy as np

    lines = []
    for mode, g in df.groupby("mode", sort=False):
        loads = sorted(g["load"].unique(), reverse=True)
        lines.append(f"\n{mode} mode: twin value, and below it the reference value or band ('!' = outside)")
        lines.append(f"{'quantity':<27}{'unit':<7}" + "".join(f"{f'{l:g} %':>13}" for l in loads))
        for q, gq in g.groupby("quantity", sort=False):
            twin, ref = [], []
            for l in loads:
                r = gq[gq["load"] == l]
                if r.empty:
                    twin.append("")
                    ref.append("")
                    continue
                r = r.iloc[0]
                twin.append(_num(r.twin) + ("" if r.ok else " !"))
                ref.append(_num(r.reference) if np.isfinite(r.reference) else f"{_num(r.low, strip=True)}-{_num(r.high, strip=True)}")
            name = q if len(q) <= 26 else q[:25] + "."
            lines.append(f"{name:<27}{gq['unit'].iloc[0]:<7}" + "".join(f"{c:>13}" for c in twin))
            src = gq["source"].iloc[0]
            label = "  reference" if "band" not in src else "  band"
            lines.append(f"{label:<34}" + "".join(f"{c:>13}" for c in ref))
    n_bad = int((~df["ok"]).sum())
    lines.append(f"\n{len(df) - n_bad} of {len(df)} checks inside their reference band or tolerance")
    from .validation import BRAKE_POWER_TOLERANCE, SPECIFIC_CONSUMPTION_TOLERANCE

    lines.append(f"(tolerance: +-{BRAKE_POWER_TOLERANCE:.1%} around a reference value, "
                 f"+-{SPECIFIC_CONSUMPTION_TOLERANCE:.1%} around the paper's Table 1 consumption)")
    return "\n".join(lines)


def cmd_validate(args) -> int:
    from .outpath import atomic_write, check_out_file
    from .validation import validation_table

    if args.csv:
        check_out_file(args.csv, force=args.force, flag="--csv", suffixes=(".csv",))
    from .engines import active

    eng = active()
    df = validation_table(eng)
    ref = eng.reference
    with _suppress():  # a shipped file by its place in the package (data/...), a user's by its path
        ref = Path("data") / ref.relative_to(Path(__file__).resolve().parent / "data")
    print(f"dftwin {eng.label} twin against {ref} (bands are estimates, sourced there)")
    print(format_validation(df))
    if args.csv:
        atomic_write(args.csv, lambda t: df.to_csv(t, index=False))
        print(f"wrote {args.csv}")
    return 0 if bool(df["ok"].all()) else 1


# ---------------------------------------------------------------- simulate
def cmd_simulate(args) -> int:
    from .outpath import check_out_dir
    from .scenario import load_scenario
    from .uds.recorder import OWNED_FILES
    from .uds.simulation import run_scenario

    sc = load_scenario(args.scenario)
    if args.model is not None:
        _check_model_dir(args.model)
    logs = _logs_cli()
    if logs is not None:
        logs.check_simulate_log_options(args)
    check_out_dir(args.out, force=args.force, owned=(*OWNED_FILES, *SIMULATE_LOG_FILES))
    model = _load_model_for(sc, args.model)
    _RUN["out"] = args.out
    res = run_scenario(sc, args.out, force=args.force, model=model)
    _print_run(res)
    if logs is not None:
        logs.write_simulate_log(args, res.out_dir)
    return 0


#: Files `simulate --log` adds to the run folder (dftwin.logs).
SIMULATE_LOG_FILES = ("log.csv", "log.parquet", "log.json", "tags.toml")


def _logs_cli():
    """The log path's command-line parts (dftwin.logs.cli), or None in a build without them."""
    try:
        from .logs import cli as logs_cli
    except ImportError:
        return None
    return logs_cli


#: Where the running command writes its run record (for the message after a signal).
_RUN: dict[str, str] = {}


def _check_model_dir(path: str) -> None:
    """Refuse a --model that is not a model folder, even when the run would not need it."""
    from .errors import ModelFileError

    p = Path(path)
    if not p.is_dir():
        raise ModelFileError(f"--model {path}: {'not a folder' if p.exists() else 'no such folder'}; "
                             "allowed: a model folder written by `dftwin train`")
    if not (p / "model.json").is_file():
        raise ModelFileError(f"--model {path}: no model.json in it; allowed: a model folder written by `dftwin train`")


def _load_model_for(sc, model_dir):
    """The DD model when the scenario enables the UDS (clear error at start, not mid-run)."""
    if not sc.uds_enabled:
        return None
    try:
        from .ddmodel.default import load_default_model
    except ImportError:  # diagnostics not installed in this build
        return None
    return load_default_model(model_dir)


def _print_run(res) -> None:
    s = res.summary
    print(f"{s['scenario']}: {s['duration']:g} s of engine time in {res.wall_time:.2f} s wall "
          f"({s['duration'] / max(res.wall_time, 1e-9):.0f}x real time); completed: {s['completed']}")
    print("  " + ", ".join(f"{n.replace('_', ' ')}: {len(s.get(n, []))}"
                           for n in ("alarms", "mode_changes", "detections", "corrections")))
    for m in s.get("messages", []):
        print(_wrap(f"[{m.get('time', 0):6.1f} s] {m.get('severity', '')}: {m.get('text', '')}", "  "))
    if res.out_dir is not None:
        print(f"  wrote {res.out_dir}/timeseries.parquet, events.jsonl, summary.json")


_SIMULATE_EPILOG = f"""\
examples:
  dftwin simulate {EXAMPLE_SCENARIO} --out runs/speed
  dftwin simulate examples/u2_speed_and_boost_gas.toml --out runs/u2 --force
  python -c "import pandas as pd; print(pd.read_parquet('runs/u2/timeseries.parquet').tail())"

Ctrl-C or SIGTERM stops the run and still writes summary.json (completed: false, reason, every \
alarm, detection and correction so far) and the time series up to the stop.
"""


def _register_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="run a scenario file (faults, load steps, UDS on/off)",
                       description="Run a scenario TOML file through the closed loop (twin, FOS, AMS, ESS and, when "
                                   "[uds] enabled = true, the diagnostics). Writes DIR/timeseries.parquet (time [s] and "
                                   "every signal, with _measured/_corrected/_reference views), DIR/events.jsonl and "
                                   "DIR/summary.json. See examples/ for one file per fault kind and docs/scenarios.md "
                                   "for every key.", epilog=_SIMULATE_EPILOG)
    p.add_argument("scenario", type=_path_arg, help="scenario TOML file")
    p.add_argument("--out", required=True, type=_path_arg,
                   help="output folder (new or empty; an earlier run's folder with --force)")
    p.add_argument("--force", action="store_true",
                   help="replace the files of an earlier run in --out (other files are kept)")
    p.add_argument("--model", type=_path_arg, help="data-driven model folder (default: the model shipped with dftwin)")
    logs = _logs_cli()
    if logs is not None:
        logs.add_simulate_log_options(p)
        _retype(p, {"--log-interval": _float_range(0.1, 3600.0, "a logging interval", "s"), "--tags": _path_arg})
    p.set_defaults(func=cmd_simulate)


def _retype(p: argparse.ArgumentParser, types: dict[str, Callable]) -> None:
    """Give options of a parser registered elsewhere the CLI's range-checked argument types."""
    for action in p._actions:
        for opt in action.option_strings:
            if opt in types:
                action.type = types[opt]


_LOGS_EPILOGS = {
    "diagnose": """\
examples:
  dftwin simulate examples/u2_speed_and_boost_gas_no_uds.toml --out runs/u2 --log csv
  dftwin diagnose runs/u2/log.csv --tags runs/u2/tags.toml --out runs/u2-diag
  dftwin diagnose faulty.csv --tags tags.toml --model model/my-engine --out runs/diag
""",
    "train-from-log": """\
examples:
  dftwin train-from-log healthy.csv --tags tags.toml --out model/my-engine
  dftwin diagnose faulty.csv --tags tags.toml --model model/my-engine --out runs/diag
""",
}


_LIVE_EPILOGS = {
    "serve-engine": "examples:\n  export DFTWIN_OPCUA_PASSWORD=...   # writes need a user; anonymous clients only read\n"
                    "  dftwin serve-engine --case U-2 --port 4840 --user operator\n"
                    "  dftwin serve-engine --scenario examples/gas_leak.toml --time-factor 5 --modbus-port 5020\n\n"
                    "Stop with Ctrl-C. docs/live.md lists the nodes, units, status codes and NE 107 states.",
    "monitor": "examples:\n  dftwin monitor opc.tcp://127.0.0.1:4840 --duration 70 --out runs/live\n"
               "  dftwin monitor opc.tcp://127.0.0.1:4840 --closed-loop --user operator \\\n"
               "      --action-interval 15 --web 127.0.0.1:8080\n\n"
               "Closed loop is off unless asked for; every write is logged in events.jsonl.",
}


def _register_live(sub) -> None:
    from .live.cli import register_cli  # imports no asyncua until a live command runs

    register_cli(sub)
    for name, epilog in _LIVE_EPILOGS.items():
        p = sub.choices.get(name)
        if p is not None:
            p.epilog = epilog
            p.formatter_class = _Formatter


def _register_logs(sub) -> None:
    logs = _logs_cli()
    if logs is None:
        return
    logs.register_cli(sub)
    for name, epilog in _LOGS_EPILOGS.items():
        p = sub.choices.get(name)
        if p is None:
            continue
        p.epilog = epilog
        p.description = _literal_percent(p.description)
        _retype(p, {"--restarts": _int_range(1, 1000, "restarts"), "--seed": _SEED, "--out": _path_arg,
                    "--interval": _float_range(0.01, 3600.0, "a grid step", "s"), "--model": _path_arg,
                    "--tags": _path_arg})


# ---------------------------------------------------------------- doe / train / predict
def cmd_doe(args) -> int:
    import time

    from .ddmodel.doe import run_doe, table2_points
    from .outpath import atomic_write, check_out_file

    out = check_out_file(args.out, force=args.force, suffixes=(".parquet",))
    t0 = time.perf_counter()
    if args.design == "paper":
        df = run_doe(table2_points(), workers=args.workers)
    else:
        from .ddmodel.build import run_default_design

        df, _info = run_default_design(workers=args.workers, progress=sys.stderr.isatty())
    wall = time.perf_counter() - t0
    atomic_write(out, lambda t: df.to_parquet(t, index=False))
    n_bad = int((~df["converged"].astype(bool)).sum())
    print(f"DoE ({args.design} design): {len(df)} experiments ({int((df['mode'] == 1).sum())} diesel, "
          f"{int((df['mode'] == 2).sum())} gas) in {wall:.1f} s; not fully settled: {n_bad}; wrote {out}")
    return 0


#: Files `dftwin train` writes into its folder.
TRAIN_FILES = ("model.json", "weights.npz", "metrics.json", "predicted_vs_observed.png", "surface_*.png")


def _read_doe(path: str):
    import pandas as pd

    from .ddmodel import validate_doe_frame
    from .ddmodel.dataset import MODE_NAMES

    what = "a DoE parquet file written by `dftwin doe`"
    p = _input_file(path, what)
    try:
        df = pd.read_parquet(p)
    except Exception as exc:  # pyarrow raises several types for a non-parquet file
        text = " ".join(str(exc).replace(str(p), "").split()) or type(exc).__name__
        text = "no parquet magic bytes" if "magic bytes" in text else text[:80]
        raise DataFileError(f"{path}: not a readable parquet file ({text}); allowed: {what}") from None
    validate_doe_frame(df, where=str(path), outputs=list(MONITORED))
    present = sorted({int(m) for m in df["mode"].unique()})
    missing = [MODE_NAMES[m] for m in MODE_NAMES if m not in present]
    if missing:
        raise DataFileError(f"{path}: column mode holds only {', '.join(MODE_NAMES[m] for m in present)} rows; "
                            f"allowed: a DoE with both modes (1 = diesel and 2 = gas), as `dftwin doe` writes")
    return df


def cmd_train(args) -> int:
    import time

    from .ddmodel.default import data_hash
    from .outpath import check_out_dir, staged_dir

    df = _read_doe(args.doe)
    out = check_out_dir(args.out, force=args.force, owned=TRAIN_FILES)
    if args.regressor == "slice":
        from .ddmodel.build import fit_and_measure

        with staged_dir(out) as stage:
            _model, text = fit_and_measure(df, stage, regressor="slice", seed=args.seed, workers=args.workers,
                                           where=str(args.doe), progress=sys.stderr.isatty())
        print(text.replace(str(stage), str(out)))
        return 0
    from .ddmodel import train_ddmodel
    from .ddmodel.report import write_training_outputs

    t0 = time.perf_counter()
    model = train_ddmodel(df, restarts=args.restarts, seed=args.seed, where=str(args.doe), workers=args.workers)
    model.training["twin_data_hash"] = data_hash()
    model.training["train_wall_time_s"] = time.perf_counter() - t0
    with staged_dir(out) as stage:
        model.save(stage)
        summary = write_training_outputs(model, df, stage, check_load=80.0, figures=not args.no_figures)
    print(summary.replace(str(stage), str(out)))
    return 0


def cmd_predict(args) -> int:
    from .ddmodel.default import load_default_model

    op = _operating_point(args)
    model = load_default_model(args.model)
    cond = op.to_dict()
    cond["mode"] = op.mode_code
    values, std = model.predict_one(cond)
    extrapolated = bool(values.pop("extrapolated", 0.0))
    notes = []
    impossible = {}
    for k, v in values.items():
        why = _impossible(k, float(v), min(op.ambient_temperature, op.air_cooler_coolant_temperature))
        if why:
            impossible[k] = float(v)
            notes.append(f"{why}: physically impossible, not a prediction (the model extrapolates"
                         f"{' outside its trained range' if extrapolated else ''}); given as null")
    shown = {k: (None if k in impossible else _json_number(v)) for k, v in values.items()}
    if args.json:
        print(json.dumps({"operating_point": op.to_dict(), "values": shown,
                          "std": {k: _json_number(v) for k, v in std.items()}, "extrapolated": extrapolated,
                          "impossible": impossible, "notes": notes}))
        return 0
    print(f"DD model prediction (healthy engine): {op.mode} mode, {op.load:g} % load"
          + ("  [EXTRAPOLATED: an input is outside the trained range]" if extrapolated else ""))
    for k, v in shown.items():
        print(f"  {k:<32} {_num(v, 5) if v is not None else 'n/a':>12} +- {_num(2 * std.get(k, 0.0), 3):<10}"
              f" {SIGNALS[k].unit}  (+-2 std)")
    for n in notes:
        print(_wrap(f"note: {n}", ""), file=sys.stderr)
    return 0


def _register_dd(sub) -> None:
    p = sub.add_parser("doe", help="run a design of experiments on the twin (envelope or paper Table 2)",
                       description="Design of experiments on the twin at steady state. --design default covers the "
                                   "envelope (loads 10-110 %, Sobol boundary conditions, adaptive refinement; "
                                   "docs/ddmodel.md); --design paper is the full-factorial paper Table 2: 320 "
                                   "diesel-mode and 960 gas-mode experiments. Writes one row per experiment: the 7 inputs (mode as 1/2) "
                                   "and every monitored parameter, SIGNALS.md names and units.",
                       epilog="examples:\n  dftwin doe --out doe.parquet --workers 2\n  dftwin doe --design paper "
                              "--out table2.parquet\n\nThe file is written only when the whole DoE is done (about a minute).")
    p.add_argument("--out", required=True, type=_path_arg, help="output parquet file (refused if it exists, unless --force)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--workers", type=_int_range(1, 64, "worker processes"), default=1,
                   help="worker processes, 1 to 64 (default 1; the batch solver is already vectorised)")
    p.add_argument("--design", choices=("default", "paper"), default="default",
                   help="'default': loads 10-110 %% every 2.5 %% x Sobol boundary conditions + corners + adaptive "
                        "refinement (docs/ddmodel.md, a few minutes); 'paper': exactly paper Table 2 (1 280 runs)")
    p.set_defaults(func=cmd_doe)

    p = sub.add_parser("train", help="train the data-driven model of the healthy engine",
                       description="Fit the healthy-engine reference on a DoE file with both modes: load-slice "
                                   "polynomial surfaces (--regressor slice, the shipped model) or the paper's "
                                   "Bayesian-regularised networks (--regressor mlp: 7 inputs, 10 and 7 tanh neurons, "
                                   "Levenberg-Marquardt 'trainbr') per monitored parameter and mode; measured on a "
                                   "held-out set drawn independently over the envelope. Writes DIR/model.json + "
                                   "weights.npz, DIR/metrics.json and figures.",
                       epilog="examples:\n  dftwin doe --out doe.parquet && dftwin train doe.parquet --out model\n"
                              "  dftwin doe --design paper --out t2.parquet && dftwin train t2.parquet --out nn --regressor mlp\n"
                              "  dftwin simulate examples/u2_speed_and_boost_gas.toml --out runs/u2 --model model\n\n"
                              "The model files appear only when training has finished (a few minutes).")
    p.add_argument("doe", type=_path_arg, help="DoE parquet file from `dftwin doe`")
    p.add_argument("--out", required=True, type=_path_arg,
                   help="model folder (new or empty; an earlier model's folder with --force)")
    p.add_argument("--force", action="store_true", help="replace the model files in --out (other files are kept)")
    from .defaults import DEFAULT_RESTARTS

    p.add_argument("--restarts", type=_int_range(1, 1000, "restarts"), default=DEFAULT_RESTARTS,
                   help=f"random restarts per network, 1 to 1000, the best on validation kept (default {DEFAULT_RESTARTS})")
    p.add_argument("--seed", type=_SEED, default=0, help="seed of split and initial weights, 0 to 2**32-1 (default 0)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (mlp)")
    p.add_argument("--regressor", choices=("slice", "mlp"), default="slice",
                   help="'slice': load-slice polynomial surfaces, needs a --design default DoE (the shipped model); "
                        "'mlp': the paper's 7-10-7-1 trainbr networks, any DoE (e.g. --design paper)")
    p.add_argument("--workers", type=_int_range(1, 64, "worker processes"), default=2,
                   help="worker processes for the held-out twin runs / the networks (default 2)")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("predict", help="what a healthy engine does at an operating point (DD model)",
                       description="Predict every monitored parameter with its standard deviation (Bayesian posterior) "
                                   "from the data-driven model. Inputs outside the trained ranges are predicted and "
                                   "flagged as extrapolated; physically impossible values (negative emissions, "
                                   "temperatures below ambient) are withheld with a note.",
                       epilog="examples:\n  dftwin predict --mode gas --load 80\n"
                              "  dftwin predict --mode diesel --load 50 --ambient-temperature 310 --json")
    _add_conditions(p)
    p.add_argument("--model", type=_path_arg, help="model folder (default: the model shipped with dftwin)")
    p.add_argument("--json", action="store_true", help='print {"values": {...}, "std": {...}, ...}')
    p.set_defaults(func=cmd_predict)


# ---------------------------------------------------------------- case
def cmd_case(args) -> int:
    from .cases import case_scenario, run_case
    from .ddmodel.default import load_default_model
    from .outpath import check_out_dir
    from .uds.recorder import OWNED_FILES

    sc = case_scenario(args.case)
    check_out_dir(args.out, force=args.force, owned=(*OWNED_FILES, f"{sc.name}.png"))
    model = load_default_model(args.model)
    _RUN["out"] = args.out
    res = run_case(args.case, args.out, force=args.force, model=model)
    _print_run(res)
    print(f"  figure: {res.out_dir}/{res.summary['figure']}")
    print(f"  paper vs twin:{'':<33}{'paper':>12}{'twin':>12}  unit")
    for row in res.summary["paper_comparison"]:
        q = row["quantity"]
        cells = f"{_fmt(row['paper']):>12}{_fmt(row['twin']):>12}  {row['unit']}"
        if len(q) > 44:
            print(f"    {q}")
            q = ""
        print(f"    {q:<44}{cells}")
    return 0


def _fmt(v) -> str:
    if isinstance(v, (list, tuple)):
        return "-".join(_fmt(x) for x in v)
    return _num(v, 3)


def _register_case(sub) -> None:
    p = sub.add_parser("case", help="run the paper's case study U-1 (diesel) or U-2 (gas) with the UDS",
                       description="Run a built-in case of the paper (Table 4: 100 % load, speed sensor gain +5 % and "
                                   "boost sensor gain -10 % from 10 s; U-1 diesel mode, U-2 gas mode) with the UDS "
                                   "detecting and correcting. Writes the simulate outputs, a figure laid out like the "
                                   "paper's Figs. 10/11 and, in summary.json, paper_comparison: every figure the paper "
                                   "reports beside the twin's.",
                       epilog="examples:\n  dftwin case U-2 --out runs/U-2\n  dftwin case U-1 --out runs/U-1 --force")
    p.add_argument("case", choices=["U-1", "U-2"], help="case study")
    p.add_argument("--out", required=True, type=_path_arg,
                   help="output folder (new or empty; an earlier run's folder with --force)")
    p.add_argument("--force", action="store_true", help="replace the files of an earlier run in --out (other files are kept)")
    p.add_argument("--model", type=_path_arg, help="data-driven model folder (default: the model shipped with dftwin)")
    p.set_defaults(func=cmd_case)


# ---------------------------------------------------------------- campaign
#: Argument checks of `dftwin campaign` (the sub-command itself lives in dftwin.campaign.command):
#: option -> (parse function, help suffix). Applied to the campaign parser after it registers.
_CAMPAIGN_TYPES = {
    "--runs": _int_range(1, 100_000, "runs"),
    "--seed": _SEED,
    "--workers": _int_range(1, 64, "worker processes"),
    "--healthy-fraction": _float_range(0.0, 1.0, "a fraction"),
    "--duration-scale": _float_range(0.05, 1.0, "a factor"),
    "--out": _path_arg,
}

_CAMPAIGN_EPILOG = """\
examples:
  dftwin campaign --runs 20 --workers 2
  dftwin campaign --runs 200 --seed 1 --out runs/campaign      (rerun the same line to resume)
  dftwin campaign --runs 40 --families gain,stuck --duration-scale 0.25
"""


def _literal_percent(text: str | None) -> str | None:
    """Undo a ``%%`` escape in a text argparse prints verbatim (no ``%(prog)`` in it)."""
    if text is None or "%(" in text:
        return text
    return text.replace("%%", "%")


def _register_campaign(sub) -> None:
    from .campaign import register_cli

    register_cli(sub)
    p = sub.choices["campaign"]
    p.description = _literal_percent(p.description)
    theirs = _literal_percent(p.epilog) or ""
    p.epilog = theirs if "examples" in theirs else _CAMPAIGN_EPILOG + "\n" + theirs
    ranges = {"--runs": "1 to 100000", "--seed": "0 to 2**32-1", "--workers": "1 to 64", "--healthy-fraction": "0 to 1",
              "--duration-scale": "0.05 to 1"}
    for action in p._actions:
        for opt in action.option_strings:
            if opt in _CAMPAIGN_TYPES:
                action.type = _CAMPAIGN_TYPES[opt]
            if opt in ranges and action.help and ranges[opt] not in action.help:
                action.help = action.help.replace(" (default", f", {ranges[opt]} (default", 1)
    run = p.get_default("func")

    def cmd_campaign(args) -> int:
        out = getattr(args, "out", None)
        if out:  # before any work: the right kind and writable (a folder of an earlier campaign resumes)
            from .outpath import check_writable

            if Path(out).exists() and not Path(out).is_dir():
                raise OutputPathError(f"--out {out}: exists and is not a folder; allowed: a new folder, or the "
                                      "folder of an earlier campaign (resumed)")
            check_writable(out)
        _RUN["campaign"] = "1"
        return run(args)

    p.set_defaults(func=cmd_campaign)


COMMANDS: dict[str, Callable] = {"simulate": _register_simulate, "dd": _register_dd, "case": _register_case,
                                 "campaign": _register_campaign, "logs": _register_logs, "live": _register_live}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dftwin", description=DESCRIPTION, epilog=EPILOG, formatter_class=_Formatter)
    from . import __version__

    parser.add_argument("--version", action="version", version=f"dftwin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    orig_add = sub.add_parser

    def add_parser(name, **kw):
        kw.setdefault("formatter_class", _Formatter)
        return orig_add(name, **kw)

    sub.add_parser = add_parser  # every command: the same help layout

    p = sub.add_parser("steady", help="settled closed-loop values at one operating point",
                       description="Run the twin (plant + ECS) at one operating point until it settles and print every "
                                   "monitored parameter plus engine_speed (SIGNALS.md names and units). The values are "
                                   "those the transient model reaches, not a second model. At zero brake power the "
                                   "quantities per kWh (bsfc, bsec, nox, co2) and the efficiency are not defined and "
                                   "are given as n/a (null in --json) with a note.",
                       epilog="examples:\n  dftwin steady --mode gas --load 75\n"
                              "  dftwin steady --mode diesel --load 50 --load-model propeller --json")
    _add_conditions(p)
    p.add_argument("--load-model", choices=["constant_torque", "propeller"], default=None,
                   help="shaft load: generator at constant torque or propeller law (default: the engine data set's, "
                        "constant_torque for the shipped engines)")
    p.add_argument("--json", action="store_true", help='print one JSON object {"operating_point": {...}, "values": {...}}')
    p.set_defaults(func=cmd_steady)

    p = sub.add_parser("validate", help="twin against the reference data, side by side",
                       description="Settle the twin at 100, 85, 75, 50 and 25 % load in both modes and print each "
                                   "figure against its reference value or band (the engine data set's reference file; "
                                   "9L50DF: data/reference_9l50df.toml). Exit status 1 if any figure is outside.",
                       epilog="examples:\n  dftwin validate\n  dftwin validate --engine 6L50DF\n"
                              "  dftwin validate --csv validation.csv --force")
    p.add_argument("--csv", type=_path_arg, help="also write the table to this CSV file (refused if it exists, unless --force)")
    p.add_argument("--force", action="store_true", help="replace an existing --csv file")
    p.set_defaults(func=cmd_validate)

    for register in COMMANDS.values():
        register(sub)
    _add_engine_option(parser)
    return parser


def _stopped_message(cmd: str, exc: KeyboardInterrupt) -> tuple[str, int]:
    name = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
    code = 128 + int(getattr(signal, name, signal.SIGINT))
    out = _RUN.get("out")
    try:
        stopped = out is not None and json.loads(Path(out, "summary.json").read_text()).get("completed") is False
    except (OSError, ValueError, AttributeError):
        stopped = False
    if stopped:
        where = f"; the run record so far is in {out}/ (summary.json: completed false)"
    else:
        where = "; the run had not started, nothing was written" if out else ""
    how = "interrupted (Ctrl-C)" if name == "SIGINT" else f"stopped by {name}"
    return f"dftwin {cmd}: {how}{where}", code


def main(argv: Sequence[str] | None = None) -> int:
    old = _install_signal_handlers()
    try:
        return _main(argv)
    finally:
        _restore_signal_handlers(old)


def _main(argv: Sequence[str] | None) -> int:
    _one_line_warnings()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except Interrupted as exc:
        return 128 + int(getattr(signal, exc.signal_name, signal.SIGTERM))
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    cmd = args.command
    _RUN.clear()
    try:
        from .engines import using

        with using(getattr(args, "engine", None)):  # every data file of the run from this engine
            return int(args.func(args) or 0)
    except DftwinInputError as exc:
        print(f"dftwin {cmd}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        msg, code = _stopped_message(cmd, exc)
        print(msg, file=sys.stderr)
        return code
    except BrokenPipeError:  # `dftwin validate | head`
        with _suppress():
            sys.stdout = open(os.devnull, "w")
        return 0
    except OSError as exc:  # disk full, permission changed under a running command ...
        where = exc.filename if exc.filename is not None else "a file"
        print(f"dftwin {cmd}: error: {where}: {exc.strerror or exc}; allowed: a writable location with free space",
              file=sys.stderr)
        return 2
    except Exception as exc:
        if os.environ.get("DFTWIN_DEBUG"):
            raise
        print(f"dftwin {cmd}: internal error: {type(exc).__name__}: {_one_line(exc)} (a bug: please report it with "
              "the command line; DFTWIN_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


class _suppress:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return True


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
