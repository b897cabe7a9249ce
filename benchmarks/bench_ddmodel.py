"""Benchmark of the DD model (prints figures, asserts nothing).

Measures on a DoE data set (the synthetic engine-like Table 2 grid, or a DoE
parquet given with ``--doe FILE``):

1. training time per network (trainbr, paper settings, ``--restarts``);
2. prediction latency of ``DDModel.predict_one`` for one sample of all
   outputs (median of many calls, microseconds), with and without the
   standard deviations, and the throughput of a 100 000-row ``predict``;
3. accuracy and fit time on the same 90/10 split for a few outputs: our
   trainbr network vs scikit-learn ``MLPRegressor(hidden_layer_sizes=(10, 7),
   solver='lbfgs', activation='tanh')`` vs ``GaussianProcessRegressor`` with
   an anisotropic RBF + WhiteKernel (both on the same mapminmax-scaled data).

Usage::

    python benchmarks/bench_ddmodel.py [--doe FILE] [--restarts 1] [--compare nox,bsfc,...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings

import numpy as np
import pandas as pd

from dftwin.signals import MONITORED
from dftwin.ddmodel import train_ddmodel
from dftwin.ddmodel.dataset import INPUTS, split_indices
from dftwin.ddmodel.scaling import YMIN, MinMaxScaler
from dftwin.ddmodel.synthetic import synthetic_doe
from dftwin.ddmodel.trainbr import blas_single_thread

DEFAULT_COMPARE = "nox,turbine_inlet_temperature,charge_air_pressure,gas_injection_duration,bsfc"


def _pct(obs, pred):
    e = 100.0 * np.abs(pred - obs) / np.abs(obs)
    return float(e.max()), float(e.mean())


def _bench_shipped() -> None:
    """Latency of the shipped model (the EDS hot path) and of its error bands; fit time of the surfaces."""
    from dftwin.ddmodel.default import load_default_model

    m = load_default_model()
    print(f"[shipped model] {m!r}")
    for mode, load in ((1, 62.3), (2, 47.1)):
        cond = {"load": load, "mode": mode, "ambient_temperature": 305.0, "air_cooler_coolant_temperature": 303.0,
                "gvu_gas_pressure": 5.92 if mode == 1 else 5.95, "diesel_lhv": 43.0 if mode == 1 else 42.6,
                "gas_lhv": 50.0 if mode == 1 else 47.0}
        for with_std in (False, True):
            for _ in range(200):
                m.predict_one(cond, return_std=with_std)
            ts = []
            for _ in range(3000):
                t = time.perf_counter()
                m.predict_one(cond, return_std=with_std)
                ts.append(time.perf_counter() - t)
            print(f"  predict_one mode {mode}, return_std={with_std!s:5}: median {statistics.median(ts) * 1e6:7.1f} us")
        if hasattr(m, "error_band") and m.error_bands is not None:
            ts = []
            for k in range(2000):
                t = time.perf_counter()
                m.error_band({**cond, "load": load + (k % 50) * 0.01})
                ts.append(time.perf_counter() - t)
            print(f"  error_band mode {mode} (50 distinct loads, cached): median {statistics.median(ts) * 1e6:7.1f} us")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doe", help="DoE parquet file (default: synthetic Table 2 grid)")
    ap.add_argument("--restarts", type=int, default=1, help="restarts per network for the full model (default 1)")
    ap.add_argument("--max-iter", type=int, default=300)
    ap.add_argument("--compare", default=DEFAULT_COMPARE, help="comma-separated outputs for the comparison")
    ap.add_argument("--no-gp", action="store_true", help="skip the Gaussian process")
    ap.add_argument("--outputs", help="comma-separated outputs of the full model (default: all non-input columns)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2, help="training processes (pool over outputs; default 2)")
    ap.add_argument("--shipped-only", action="store_true", help="only time the shipped model (predict_one, error_band)")
    a = ap.parse_args(argv)
    _bench_shipped()
    if a.shipped_only:
        return 0

    doe = pd.read_parquet(a.doe) if a.doe else synthetic_doe()
    src = a.doe or "synthetic Table 2 grid"
    outputs = a.outputs.split(",") if a.outputs else [c for c in MONITORED if c in doe.columns]
    print(f"data: {src}: {len(doe)} rows, modes {sorted(doe['mode'].unique().tolist())}, {len(outputs)} outputs")

    # 0. the shipped regressor: load-slice surfaces of every output, both modes ----------
    if a.doe:
        from dftwin.ddmodel.slicemodel import train_slice_model

        try:
            t0, c0 = time.perf_counter(), time.process_time()
            train_slice_model(doe)
            print(f"\n[training, load-slice surfaces (shipped regressor)] all outputs, both modes: "
                  f"{time.perf_counter() - t0:.2f} s wall, {time.process_time() - c0:.2f} s CPU")
        except Exception as exc:  # a design without condition samples per load level (e.g. Table 2)
            print(f"\n[training, load-slice surfaces] not applicable to this DoE: {exc}")

    # 1. training --------------------------------------------------------------
    t0 = time.perf_counter()
    model = train_ddmodel(doe, outputs=outputs, restarts=a.restarts, seed=a.seed, progress=False, max_iter=a.max_iter,
                          workers=a.workers)
    total = time.perf_counter() - t0
    mf = model.metrics_frame()
    act = mf[~mf["inactive"]]
    per_restart = act["train_time"] / a.restarts
    print(f"\n[training] hidden={model.hidden}, max_iter={a.max_iter}, restarts={a.restarts}, workers={a.workers}")
    print(f"  {len(act)} active networks ({len(mf) - len(act)} inactive) in {total:.1f} s wall "
          f"(target for all networks <= 120 s on 2 cores: {'OK' if total <= 120.0 else 'ABOVE TARGET'}); "
          f"sum over networks {act['train_time'].sum():.1f} s")
    print(f"  per network and restart: median {per_restart.median():.2f} s, max {per_restart.max():.2f} s "
          f"(diesel median {per_restart[act['mode'] == 1].median():.2f} s, gas {per_restart[act['mode'] == 2].median():.2f} s)")
    if "val_max_abs_pct_error" in act:
        v = act["val_max_abs_pct_error"].dropna()
        print(f"  validation max abs % error over networks: median {v.median():.4f} %, worst {v.max():.4f} % "
              f"({act.loc[v.idxmax(), 'output']}, mode {act.loc[v.idxmax(), 'mode']}); "
              f"networks <= 0.2 %: {(v <= 0.2).sum()}/{len(v)}")
    cols = ["output", "mode", "val_max_abs_pct_error", "val_mean_abs_pct_error", "gamma", "best_iteration", "stop_reason"]
    with pd.option_context("display.width", 160, "display.max_rows", 100):
        print(act[[c for c in cols if c in act]].to_string(index=False, float_format=lambda x: f"{x:.4g}"))

    # 2. latency / throughput ----------------------------------------------------
    print(f"\n[prediction] {len(model.outputs)} outputs")
    for mode in model.modes:
        row = doe[doe["mode"] == mode].iloc[len(doe[doe["mode"] == mode]) // 2]
        cond = {c: float(row[c]) for c in INPUTS}
        for with_std in (False, True):
            for _ in range(200):
                model.predict_one(cond, return_std=with_std)
            ts = []
            for _ in range(5000):
                t = time.perf_counter()
                model.predict_one(cond, return_std=with_std)
                ts.append(time.perf_counter() - t)
            print(f"  predict_one mode {mode}, return_std={with_std!s:5}: median {statistics.median(ts) * 1e6:7.1f} us")
    big = doe.sample(100_000, replace=True, random_state=1)[list(INPUTS)].reset_index(drop=True)
    t = time.perf_counter()
    model.predict(big)
    dt = time.perf_counter() - t
    print(f"  predict 100 000 rows (mixed modes): {dt:.2f} s = {1e5 / dt:,.0f} rows/s")
    sub = big.iloc[:10_000]
    t = time.perf_counter()
    model.predict(sub, return_std=True)
    dt = time.perf_counter() - t
    print(f"  predict with std, 10 000 rows: {dt:.2f} s = {1e4 / dt:,.0f} rows/s")

    # 3. comparison ----------------------------------------------------------------
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.neural_network import MLPRegressor

    comp = [c for c in a.compare.split(",") if c in outputs]
    print(f"\n[comparison] same 90/10 split per mode (seed {a.seed}); max / mean abs % error on validation; fit time")
    print("  (MLP: tol=1e-12, max_iter=5000; trainbr time per restart)")
    print(f"  {'output':28s} {'mode':>4s} | {'trainbr':>24s} | {'MLP lbfgs (10,7)':>24s} | {'GP RBF+White':>24s}")
    for o in comp:
        for mode in model.modes:
            net = model.network(o, mode)
            if not net.active:
                continue
            d = doe[doe["mode"] == mode]
            x = d[list(INPUTS)].to_numpy(float)
            y = d[o].to_numpy(float)
            if np.any(np.abs(y) < 1e-9):
                continue
            tr, va = split_indices(len(d), a.seed, 0.1, stream=mode)
            sc = MinMaxScaler.fit(x[tr])
            xs = sc.transform(x)
            xs[:, sc.constant] = YMIN
            xs = xs[:, ~sc.constant]
            osc = MinMaxScaler.fit(y[tr])
            ts = osc.transform(y)
            met = net.metrics
            cells = [f"{met['val_max_abs_pct_error']:8.1e} {met['val_mean_abs_pct_error']:8.1e} {met['train_time'] / a.restarts:5.1f}s"]
            with warnings.catch_warnings(), blas_single_thread():
                warnings.simplefilter("ignore", ConvergenceWarning)
                t = time.perf_counter()
                mlp = MLPRegressor(hidden_layer_sizes=(10, 7), solver="lbfgs", activation="tanh", max_iter=5000, max_fun=100000,
                                   tol=1e-12, random_state=a.seed).fit(xs[tr], ts[tr])
                tm = time.perf_counter() - t
                p = osc.inverse(mlp.predict(xs[va]))
                mx, mn = _pct(y[va], p)
                cells.append(f"{mx:8.1e} {mn:8.1e} {tm:5.1f}s")
                if a.no_gp:
                    cells.append(f"{'-':>24s}")
                else:
                    k = ConstantKernel(1.0) * RBF(length_scale=np.ones(xs.shape[1]), length_scale_bounds=(1e-2, 1e3)) \
                        + WhiteKernel(1e-6, noise_level_bounds=(1e-12, 1e-1))
                    t = time.perf_counter()
                    gp = GaussianProcessRegressor(k, normalize_y=True, random_state=a.seed).fit(xs[tr], ts[tr])
                    tg = time.perf_counter() - t
                    p = osc.inverse(gp.predict(xs[va]))
                    mx, mn = _pct(y[va], p)
                    cells.append(f"{mx:8.1e} {mn:8.1e} {tg:5.1f}s")
            print(f"  {o:28s} {mode:4d} | " + " | ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
