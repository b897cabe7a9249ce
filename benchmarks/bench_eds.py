"""Benchmark of one EDS cycle (:meth:`dftwin.eds.EngineDiagnostics.update`) at steady conditions.

Issue 8 figures (``--modes``, the default): per mode (diesel at the U-1 operating point, gas at
U-2, both 100 % load), ``--repeats`` runs, each giving

- the median time of one steady cycle [us] (realistic transmitter noise, healthy engine,
  ``--cycles`` cycles after a warm-up of 100); target <= 20 us; and the mean (which also holds
  the work done every 10th cycle: the noise test's block sums and check);
- the median time of one episode cycle [ms]: the cycles of a fault episode (a 3 % charge air
  temperature error) in which the competing hypotheses were fitted (``_decide``);

printed as the median over the repeats and their spread (min - max). Timed with the CPU time of
the process, all its threads (``time.process_time``: a shared machine's other processes do not
count, numpy's BLAS threads do; ``--wall`` for the wall clock). ``--base-src DIR`` runs
the same measurement on another source tree (e.g. the code before a change: a worktree of the
old commit, ``DIR`` its ``src``) in a subprocess and prints both, before / after.

The older single-point figures (``--single``): the median time of one cycle [us] of one engine,
U-2 operating point, after a warm-up of 100 cycles, for:

- noise-free readings (the DD prediction reused: conditions constant);
- readings with the realistic transmitter noise of ``data/eds.toml [residuals.noise]``
  (the healthy engine as the EDS meets it); target <= 20 us (issue 8);
- a fault episode (a 3 % charge air temperature error: the hypotheses are fitted every cycle).

``--profile`` prints the 25 most expensive functions (cumulative) of the noisy steady run.
``--parts`` prints the median time of each part of the noisy steady cycle (failure checks, steady
test, buffers, noise test, ...; medians, so that a shared machine's preemptions do not count; the
wrappers add ~0.3 us per call, so the parts sum to more than the cycle). The rest of ``_update``
(the EC / RD / zone arithmetic, the conditions, the state machines, ``np.errstate``) is what the
parts leave of it.

Run: ``python benchmarks/bench_eds.py [--cycles N] [--repeats R] [--base-src DIR]`` or
``python benchmarks/bench_eds.py --single [--cycles N] [--profile] [--parts]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from dftwin.cases import case_scenario
from dftwin.ddmodel.default import load_default_model
from dftwin.eds import EngineDiagnostics
from dftwin.uds.simulation import UnifiedDigitalSystem


def operating_point(model, case: str = "U-2"):
    """Readings, conditions and actuator pairs of the healthy operating point of ``case`` at t = 0."""
    uds = UnifiedDigitalSystem(case_scenario(case), model=model)
    tw = uds.twin
    out = tw.outputs
    uds._measure(0.0, out)
    view = uds._calculated(uds.corrected, out)
    acts = {"fuel_rack": (0.0, 0.0), "waste_gate_valve": (tw._xs[7], tw._xs[7]), "gvu_valve": (tw._xs[8], tw._xs[8])}
    return view, uds._conditions(), acts


def readings(view: dict, noise: dict, n: int, deviation: dict | None = None, seed: int = 0) -> list[dict]:
    """``n`` cycles of readings: ``view`` x (1 + deviation) + Gaussian noise [signal units]."""
    rng = np.random.default_rng(seed)
    dev = deviation or {}
    return [{k: v * (1.0 + dev.get(k, 0.0)) + noise.get(k, 0.0) * rng.standard_normal() for k, v in view.items()}
            for _ in range(n)]


#: The clock of the cycle timings: the CPU time of the process, all its threads (on a shared machine the wall clock also
#: counts the time other processes hold the core; ``--wall`` selects it)
CLOCK = [time.process_time]
#: The mean time of one cycle [us] of the last :func:`time_cycles` run.
LAST_MEAN = [float("nan")]


def time_cycles(model, rows: list[dict], cond: dict, acts: dict, warmup: int = 100) -> float:
    """Median time of one ``update`` over ``rows`` after ``warmup`` cycles [us]."""
    eds = EngineDiagnostics(model)
    ts = []
    clock = CLOCK[0]
    for k, v in enumerate(rows):
        t0 = clock()
        eds.update(0.1 * k, v, cond, acts)
        if k >= warmup:
            ts.append(clock() - t0)
    if eds._internal_error:  # update() reports a bug once and suspends judgement: a fast cycle that does nothing
        raise RuntimeError(f"EDS internal error during the benchmark: {eds.messages[-1]['text']}")
    LAST_MEAN[0] = statistics.fmean(ts) * 1e6  # (the mean holds the work done every 10th cycle; the median not)
    return statistics.median(ts) * 1e6


def time_parts(model, rows: list[dict], cond: dict, acts: dict, warmup: int = 100) -> dict[str, tuple[float, float]]:
    """Median time of each part of the cycle [us] and its calls per cycle, over ``rows`` after ``warmup``."""
    from dftwin.eds import diagnostics, failures, lag, monitoring, noise_check, steady

    parts = [(diagnostics.EngineDiagnostics, "_update_quiet"), (failures.SensorFailureDetector, "update"),
             (steady.SteadyDetector, "update"), (monitoring.RingBuffer, "push"), (monitoring.RingBuffer, "push_mean"),
             (monitoring.ZoneRing, "push_row"),
             (monitoring.RingBuffer, "mean"), (noise_check.NoiseVarianceTest, "push"),
             (failures.ActuatorMonitor, "update"), (lag.LagMonitor, "update"), (diagnostics.EngineDiagnostics, "_judge"),
             (diagnostics.EngineDiagnostics, "_noise_check")]
    acc: dict[str, list[float]] = {}
    saved = []
    pc = time.perf_counter

    def wrap(cls, name):
        f = getattr(cls, name)
        key = f"{cls.__name__}.{name}"
        acc[key] = []
        saved.append((cls, name, f))

        def timed(*a, **k):
            t0 = pc()
            r = f(*a, **k)
            acc[key].append(pc() - t0)
            return r
        setattr(cls, name, timed)

    array = diagnostics._array  # the readings mapping -> array (a module function)
    acc["_array (readings -> array)"] = []

    def timed_array(*a):
        t0 = pc()
        r = array(*a)
        acc["_array (readings -> array)"].append(pc() - t0)
        return r

    try:
        diagnostics._array = timed_array
        for cls, name in parts:
            wrap(cls, name)
        eds = EngineDiagnostics(model)
        for k, v in enumerate(rows):
            if k == warmup:
                for lst in acc.values():
                    lst.clear()
            eds.update(0.1 * k, v, cond, acts)
    finally:
        diagnostics._array = array
        for cls, name, f in saved:
            setattr(cls, name, f)
    n = max(1, len(rows) - warmup)
    return {k: (statistics.median(v) * 1e6, len(v) / n) for k, v in acc.items() if v}


def time_episode_cycles(model, rows: list[dict], cond: dict, acts: dict) -> tuple[float, int]:
    """Median time [ms] of the cycles over ``rows`` in which the hypotheses were fitted, and their number."""
    from dftwin.eds import diagnostics

    calls = [0]
    orig = diagnostics.EngineDiagnostics._decide

    def counted(self, *a, **k):
        calls[0] += 1
        return orig(self, *a, **k)

    eds = EngineDiagnostics(model)
    ts = []
    clock = CLOCK[0]
    try:
        diagnostics.EngineDiagnostics._decide = counted
        for k, v in enumerate(rows):
            n0 = calls[0]
            t0 = clock()
            eds.update(0.1 * k, v, cond, acts)
            dt = clock() - t0
            if calls[0] > n0:
                ts.append(dt)
    finally:
        diagnostics.EngineDiagnostics._decide = orig
    if eds._internal_error:
        raise RuntimeError(f"EDS internal error during the benchmark: {eds.messages[-1]['text']}")
    return (statistics.median(ts) * 1e3 if ts else float("nan")), len(ts)


def measure_modes(cycles: int, repeats: int) -> dict:
    """Per mode (U-1 diesel, U-2 gas): per repeat the steady median [us] and the episode median [ms]."""
    model = load_default_model()
    out = {}
    for mode, case in (("diesel", "U-1"), ("gas", "U-2")):
        view, cond, acts = operating_point(model, case)
        noise = EngineDiagnostics(model).hcfg.noise
        steady_rows = readings(view, noise, cycles + 100)
        fault_rows = readings(view, noise, 400, {"charge_air_temperature": 0.03}, seed=1)
        st, st_mean, ep, n_ep = [], [], [], 0
        for _ in range(repeats):
            st.append(time_cycles(model, steady_rows, cond, acts))
            st_mean.append(LAST_MEAN[0])
            m, n_ep = time_episode_cycles(model, fault_rows, cond, acts)
            ep.append(m)
        out[mode] = {"steady_us": st, "steady_mean_us": st_mean, "episode_ms": ep, "episode_cycles": n_ep}
    return out


def _fmt(xs: list[float], unit: str) -> str:
    return f"{statistics.median(xs):7.2f} {unit} (spread {min(xs):.2f}-{max(xs):.2f})"


def report_modes(after: dict, before: dict | None) -> None:
    clock = "wall clock" if CLOCK[0] is time.perf_counter else "CPU time of the process"
    print(f"EDS cycle time (issue 8, {clock}), median over repeats (spread = min-max of the repeats' medians):")
    for mode in after:
        a = after[mode]
        b = before.get(mode) if before else None
        print(f"  {mode:6s} steady cycle  : after {_fmt(a['steady_us'], 'us')}"
              + (f"   before {_fmt(b['steady_us'], 'us')}" if b else "") + "   target <= 20 us")
        if "steady_mean_us" in a:
            print(f"  {mode:6s} steady (mean) : after {_fmt(a['steady_mean_us'], 'us')}"
                  + (f"   before {_fmt(b['steady_mean_us'], 'us')}" if b and "steady_mean_us" in b else "")
                  + "   (the mean: with the work of every 10th cycle)")
        print(f"  {mode:6s} episode cycle : after {_fmt(a['episode_ms'], 'ms')}"
              + (f"   before {_fmt(b['episode_ms'], 'ms')}" if b else "")
              + f"   ({a['episode_cycles']} judged cycles per run)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=None, help="steady cycles per run (default 3000 single, 1500 modes)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--base-src", default=None, help="source tree (its src folder) of the code to compare with")
    ap.add_argument("--json", action="store_true", help="print the per-mode figures as JSON (for --base-src)")
    ap.add_argument("--single", action="store_true", help="the single-point figures (U-2, noise-free / noisy / fault)")
    ap.add_argument("--wall", action="store_true", help="time with the wall clock (default: the process CPU time)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--parts", action="store_true")
    a = ap.parse_args()
    if a.wall:
        CLOCK[0] = time.perf_counter
    if a.single or a.profile or a.parts:
        single(a)
        return
    cycles = a.cycles or 1500
    before = None
    if a.base_src:
        env = {**os.environ, "PYTHONPATH": a.base_src}
        cmd = [sys.executable, os.path.abspath(__file__), "--json", "--cycles", str(cycles), "--repeats", str(a.repeats)]
        cmd += ["--wall"] if a.wall else []
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        before = json.loads(p.stdout.strip().splitlines()[-1])
    after = measure_modes(cycles, a.repeats)
    if a.json:
        print(json.dumps(after))
        return
    report_modes(after, before)


def single(a) -> None:
    model = load_default_model()
    view, cond, acts = operating_point(model)
    noise = EngineDiagnostics(model).hcfg.noise
    n = (a.cycles or 3000) + 100
    clean = time_cycles(model, [view] * n, cond, acts)
    noisy_rows = readings(view, noise, n)
    noisy = time_cycles(model, noisy_rows, cond, acts)
    fault = time_cycles(model, readings(view, noise, n, {"charge_air_temperature": 0.03}, seed=1), cond, acts)
    print(f"EDS cycle, one engine, steady conditions, noise-free readings: {clean:.1f} us median")
    print(f"EDS cycle, one engine, steady conditions, realistic sensor noise: {noisy:.1f} us median; target <= 20 us")
    print(f"EDS cycle during a fault episode (hypotheses fitted every cycle): {fault:.1f} us median")
    if a.parts:
        print("parts of the noisy steady cycle (median per call [us], calls per cycle):")
        for key, (med, per) in time_parts(model, noisy_rows, cond, acts).items():
            print(f"  {key:36s} {med:7.2f} us x {per:.2f}")
    if a.profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()
        pr.enable()
        time_cycles(model, noisy_rows, cond, acts)
        pr.disable()
        pstats.Stats(pr).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
