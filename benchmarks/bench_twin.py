"""Benchmarks of the twin (prints figures, no asserts).

(a) real-time factor of a 70 s single-engine transient (gas, 100 % then a load
    step to 90 % at 30 s): engine seconds per wall second, best of 3, and per CPU second of
    the process (what the code costs, whatever else runs on the machine);
(b) the steady states of the paper's Table 2 grid (1 280 points) as one batch:
    ``steady_state`` (warm start from the cached settled table, then the settling
    criterion, the path of every user call and of the DoE), the DoE runner
    ``run_doe(design="paper")`` in one process, and the cold settle from the twin's rough
    initial guess (no warm start); wall and CPU time, how many converged;
(c) with ``--profile``: where a single-engine step spends its time;
(d) with ``--doe``: wall time of the full default DoE of the DD model (envelope design plus
    its adaptive step, :func:`dftwin.ddmodel.build.run_default_design`, 2 worker processes),
    and the CPU time of the parent and of the workers.

Targets (issue #14): (a) >= 500x, (b) <= 5 s, (d) <= 60 s on the project's 2-core machine.
The machine is shared: the wall figures depend on what else runs (the load average is
printed before and after); the CPU figures much less so.

Run: ``python benchmarks/bench_twin.py [--profile] [--skip-grid] [--doe]``
"""

from __future__ import annotations

import argparse
import cProfile
import io
import itertools
import pstats
import time

import numpy as np

from dftwin.operating_point import OperatingPoint
from dftwin.twin import EngineTwin

RTF_TARGET = 500.0  # engine s per wall s (issue #14)
GRID_TARGET = 5.0  # s wall (issue #14)
DOE_TARGET = 60.0  # s wall, full default DoE on 2 cores (issue #14)

LOADS = (25.0, 50.0, 75.0, 85.0, 100.0)
AMBIENT = (298.1, 304.8, 311.4, 318.1)
COOLANT = (298.1, 304.6, 306.8, 311.1)
DIESEL_LHV = (42.0, 43.3, 44.6, 46.0)
GVU = (5.92, 5.96, 6.00)
GAS_LHV = (45.0, 46.6, 48.3, 50.0)


def table2_grid() -> list[OperatingPoint]:
    """The paper's Table 2 design: 320 diesel + 960 gas points."""
    pts = [OperatingPoint("diesel", l, a, c, 5.92, d, 50.0)
           for l, a, c, d in itertools.product(LOADS, AMBIENT, COOLANT, DIESEL_LHV)]
    pts += [OperatingPoint("gas", l, a, c, g, 42.6, q)
            for l, a, c, g, q in itertools.product(LOADS, AMBIENT, COOLANT, GVU, GAS_LHV)]
    return pts


def transient_once() -> tuple[float, float]:
    twin = EngineTwin(OperatingPoint("gas", 100.0))
    t0, c0 = time.perf_counter(), time.process_time()
    twin.run(70.0, load=lambda t: 100.0 if t < 30.0 else 90.0)
    return time.perf_counter() - t0, time.process_time() - c0


def bench_rtf(repeats: int = 3) -> None:
    runs = [transient_once() for _ in range(repeats)]
    best = min(w for w, _ in runs)
    cpu = min(c for _, c in runs)
    print(f"(a) 70 s gas transient (100 % -> 90 % at 30 s), {int(round(70 / 0.02))} steps of 20 ms")
    print(f"    wall best of {repeats}: {best:.3f} s (all: {', '.join(f'{w:.3f}' for w, _ in runs)}); "
          f"CPU best {cpu:.3f} s")
    for what, t in (("wall", best), ("CPU", cpu)):
        print(f"    real-time factor ({what:4}): {70.0 / t:8.1f} x   target >= {RTF_TARGET:g} x   "
              f"{'OK' if 70.0 / t >= RTF_TARGET else 'BELOW TARGET'}   ({1e6 * t / 3500:.0f} us per step)")


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    r = fn()
    return r, time.perf_counter() - t0, time.process_time() - c0


def bench_grid() -> None:
    from dftwin.ddmodel.doe import run_doe, table2_points
    from dftwin.twin import steady_state
    from dftwin.uds.warm_start import warm_start

    pts = table2_grid()
    assert len(pts) == 1280
    warm_start(EngineTwin(pts[:2]))  # the warm-start table, built once per data set (cached), is not timed
    print(f"(b) Table 2 grid: {len(pts)} steady states as one batch")
    res, wall, cpu = _timed(lambda: steady_state(pts))
    print(f"    steady_state (warm start): wall {wall:.2f} s, CPU {cpu:.2f} s   target <= {GRID_TARGET:g} s   "
          f"{'OK' if min(wall, cpu) <= GRID_TARGET else 'ABOVE TARGET'} (wall {'OK' if wall <= GRID_TARGET else 'above'})"
          f";  converged {bool(np.all(res['converged']))}")
    df, wall, cpu = _timed(lambda: run_doe(table2_points(), workers=1, progress=False))
    print(f"    run_doe(design='paper'), 1 process, batches of 160: wall {wall:.2f} s, CPU {cpu:.2f} s;  "
          f"converged {int(df['converged'].sum())} of {len(df)}")
    t0, c0 = time.perf_counter(), time.process_time()
    twin = EngineTwin(pts)
    ok = twin.settle()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    # per-point convergence: change over one more 2 s window
    keys = list(twin.values())
    before = np.stack([twin.outputs[k] for k in keys])
    twin.run(2.0)
    after = np.stack([twin.outputs[k] for k in keys])
    per_point = np.all(np.abs(after - before) / np.maximum(np.abs(after), 1.0) < 2e-6, axis=0)
    print(f"    cold settle (rough initial guess, no warm start): wall {wall:.2f} s, CPU {cpu:.2f} s "
          f"(engine time {twin.time - 2.0:.0f} s)")
    print(f"    converged (batch flag): {ok};  per point: {int(per_point.sum())} of {len(pts)}")
    for i in np.flatnonzero(~per_point)[:20]:
        p = pts[i]
        print(f"      not settled: {p.mode} {p.load:g} % ambient {p.ambient_temperature:g} K coolant "
              f"{p.air_cooler_coolant_temperature:g} K gvu {p.gvu_gas_pressure:g} bar LHV d/g {p.diesel_lhv:g}/{p.gas_lhv:g}")
    n_fin = int(np.all(np.isfinite(np.stack([twin.outputs[k] for k in keys])), axis=0).sum())
    print(f"    finite outputs: {n_fin} of {len(pts)}")


def profile_step(steps: int = 3000, top: int = 18) -> None:
    twin = EngineTwin(OperatingPoint("gas", 100.0))
    for _ in range(100):
        twin.step()
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(steps):
        twin.step()
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(top)
    print(f"(c) cProfile of {steps} single-engine steps (gas 100 %), sorted by own time")
    print(s.getvalue())
    # split by component (cumulative time under the profiler; step may take a scalar fast path
    # for one engine, so calling Plant.evaluate on the array state directly would time another path)
    st = pstats.Stats(pr).stats
    cum = {}
    for (fname, _line, func), (_cc, _nc, _tt, ct, _callers) in st.items():
        for key, (f_end, f_name) in {"Plant.evaluate": ("engine/plant.py", "evaluate"),
                                     "EngineControlSystem.update": ("control/ecs.py", "update"),
                                     "EngineTwin.step": ("twin.py", "step")}.items():
            if fname.endswith(f_end) and func == f_name:
                cum[key] = cum.get(key, 0.0) + ct
    total = cum.get("EngineTwin.step", float("nan"))
    print("    share of EngineTwin.step (profiled): " + ", ".join(
        f"{k} {100 * v / total:.0f} % ({1e6 * v / steps:.0f} us/step)" for k, v in cum.items()))
    t0 = time.perf_counter()
    for _ in range(steps):
        twin.step()
    print(f"    EngineTwin.step without profiler: {1e6 * (time.perf_counter() - t0) / steps:.0f} us")


def bench_doe() -> None:
    import resource

    from dftwin.ddmodel.build import run_default_design

    t0, c0 = time.perf_counter(), time.process_time()
    df, info = run_default_design(workers=2, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"(d) full default DoE: {len(df)} design rows ({info['n_base']} base + adaptive levels "
          f"{info['added_loads']}), {info['validation_rows']} validation rows")
    print(f"    wall: {wall:.1f} s   target <= {DOE_TARGET:g} s   {'OK' if wall <= DOE_TARGET else 'ABOVE TARGET'};  "
          f"CPU: parent {cpu:.1f} s, 2 workers {children.ru_utime + children.ru_stime:.1f} s together")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", action="store_true", help="also profile a single-engine step")
    ap.add_argument("--skip-grid", action="store_true", help="skip the 1 280-point grid")
    ap.add_argument("--doe", action="store_true", help="also run the full default DoE (2 workers)")
    a = ap.parse_args()
    import os

    def load() -> str:
        return f"load average (1, 5, 15 min): {', '.join(f'{v:.1f}' for v in os.getloadavg())} on {os.cpu_count()} cores"

    print(load())
    bench_rtf()
    if not a.skip_grid:
        bench_grid()
    if a.profile:
        profile_step()
    if a.doe:
        bench_doe()
    print(load())


if __name__ == "__main__":
    main()
