"""Train the reference from a healthy log of varied operation and print the held-out error per output.

A healthy gas-mode (or diesel) run of `--hours` of engine time with a new demanded load every
`--plateau` s (seeded uniform draw in 30-100 %), campaign sensor noise on the transmitters,
written as a log of the built-in map (1 s instantaneous, or `--log-interval 60 --log-statistic avg`),
then `dftwin.logs.train_from_log` with whole plateaus held out. Prints per output the held-out error
per held-out plateau (the reference's error) and per steady window (with one window's sampling
noise), the window scatter, and the error against the twin's noise-free steady state at the held-out
plateaus (the truth a real log cannot give). `--order zigzag` visits the drawn loads up through every
other one and back down (short loading ramps), `random` in the order drawn.

    python benchmarks/bench_train_from_log.py --hours 3 --mode gas --restarts 2 --keep runs/g3
    python benchmarks/bench_train_from_log.py --hours 3 --mode gas --keep runs/g3 --log-interval 60 --log-statistic avg
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--plateau", type=float, default=300.0)
    ap.add_argument("--plateau-max", type=float, default=None,
                    help="draw each plateau's length uniformly in [--plateau, --plateau-max] s (default: all --plateau)")
    ap.add_argument("--mode", default="gas", choices=["gas", "diesel", "mixed"],
                    help="mixed: the first half of the hours in gas mode, then a fuel changeover to diesel (one log)")
    ap.add_argument("--restarts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--order", default="random", choices=["random", "zigzag"])
    ap.add_argument("--log-interval", type=float, default=1.0, help="logging period [s]")
    ap.add_argument("--log-statistic", default="inst", choices=["inst", "avg"])
    ap.add_argument("--keep", help="simulate into this directory and keep the run, log and model (reused when "
                                   "it already holds a log)")
    a = ap.parse_args(argv)
    from dftwin.faults.spec import FaultSpec
    from dftwin.logs.train_from_log import train_from_log
    from dftwin.logs.writer import write_log
    from dftwin.operating_point import OperatingPoint
    from dftwin.scenario import LoadStep, Scenario
    from dftwin.uds.simulation import run_scenario

    rng = np.random.default_rng(a.seed)
    noise = {"engine_speed": 0.1, "brake_power": 17.5, "charge_air_pressure": 0.012, "turbocharger_speed": 28.0,
             "turbine_inlet_temperature": 2.3, "charge_air_mass_flow": 0.056, "max_cylinder_pressure": 0.72,
             "charge_air_temperature": 0.64, "turbine_outlet_temperature": 1.9, "turbine_inlet_pressure": 0.011}
    modes = ["gas", "diesel"] if a.mode == "mixed" else [a.mode]
    dur = a.hours * 3600.0 / len(modes)

    def scenario(mode: str, seed: int) -> Scenario:
        pmax = a.plateau if a.plateau_max is None else max(a.plateau, a.plateau_max)
        lengths = []
        while sum(lengths) + a.plateau <= dur + 1e-9:
            lengths.append(float(np.round(rng.uniform(a.plateau, pmax))) if pmax > a.plateau else a.plateau)
        n = len(lengths)
        starts = np.concatenate(([0.0], np.cumsum(lengths)[:-1]))
        loads = np.round(rng.uniform(30.0, 100.0, n), 1)
        if a.order == "zigzag":
            srt = np.sort(loads)
            loads = np.concatenate([srt[0::2], srt[1::2][::-1]])
        return Scenario(name=f"healthy-varied-{mode}", duration=dur, operating_point=OperatingPoint(mode, float(loads[0])),
                        uds_enabled=False, faults=tuple(FaultSpec(s, "noise", v, 0.0) for s, v in noise.items()),
                        load_steps=tuple(LoadStep(float(starts[i]), float(ld)) for i, ld in enumerate(loads) if i),
                        seed=seed)

    scenarios = [scenario(m, a.seed + i) for i, m in enumerate(modes)]
    n = sum(len(s.load_steps) + 1 for s in scenarios)
    with tempfile.TemporaryDirectory() as td:
        base = Path(a.keep) if a.keep else Path(td)
        t0 = time.perf_counter()
        tag = f"{a.log_statistic}{a.log_interval:g}"
        logdir = base / f"log-{tag}"
        log = logdir / "log.csv"
        parts = []
        for i, sc in enumerate(scenarios):
            run = base / ("run" if len(scenarios) == 1 else f"run-{sc.operating_point.mode}")
            if not (run / "timeseries.parquet").is_file():
                run_scenario(sc, run, show_progress=False)
            part = logdir if len(scenarios) == 1 else base / f"log-{tag}-{sc.operating_point.mode}"
            # one logger clock: each part starts 2 s after the previous one ended (clock drift: still in order)
            start = (pd.Timestamp("2026-03-02 08:00:00") + pd.Timedelta(seconds=i * (dur + 2.0))).strftime("%Y-%m-%d %H:%M:%S")
            if not (part / "log.csv").is_file():
                write_log(run, "csv", out=part, interval=a.log_interval, statistic=a.log_statistic, start=start,
                          seed=i)
            parts.append(part)
        if len(parts) > 1 and not log.is_file():
            logdir.mkdir(parents=True, exist_ok=True)
            lines = []
            for j, part in enumerate(parts):
                text = (part / "log.csv").read_text(encoding="utf-8").splitlines()
                lines += text if j == 0 else text[1:]
            log.write_text("\n".join(lines) + "\n", encoding="utf-8")
            (logdir / "tags.toml").write_text((parts[0] / "tags.toml").read_text(encoding="utf-8"), encoding="utf-8")
        t1 = time.perf_counter()
        cov = train_from_log(log, logdir / "tags.toml", base / f"model-{tag}", restarts=a.restarts, progress=False,
                             force=True)
        t2 = time.perf_counter()
        truth = {m: _truth_errors(base / f"model-{tag}", m) for m in modes}
    print(f"{a.hours:g} h {a.mode}, {n} plateaus: simulated in {t1 - t0:.0f} s, trained in {t2 - t1:.0f} s; "
          f"{cov['holdout']}")
    worst = []
    for mode in modes:
        key = "2" if mode == "gas" else "1"
        worst += _print_mode(mode, cov["modes"][key], cov["heldout"][key], truth[mode])
    print(f"worst per plateau {max(worst):.2f} %")
    return 0


def _print_mode(mode: str, md: dict, held: dict, truth: dict) -> list[float]:
    """Print one mode's held-out table; return its per-plateau errors [%]."""
    print(f"{mode}: {md['windows']} training windows, loads {md['load']}")
    print(f"  {'output':<28} per held-out plateau max / mean [%] | reference rms net of noise [%] | "
          "per window max / mean [%] | window scatter [%] | against the twin [%]")
    for o, e in sorted(held.items(), key=lambda kv: -kv[1]["max_abs_pct"]):
        sc_ = e["window_scatter_pct"]
        print(f"  {o:<28} {e['max_abs_pct']:6.2f} / {e['mean_abs_pct']:5.2f} ({e['plateaus']}) | "
              f"{e['reference_rms_pct']:5.2f} (noise {e['plateau_noise_pct']:4.2f}) | "
              f"{e['window_max_abs_pct']:6.2f} / {e['window_mean_abs_pct']:5.2f} ({e['windows']}) | "
              f"{sc_ if sc_ is not None else float('nan'):5.2f} | {truth.get(o, float('nan')):5.2f}")
    print(f"  outputs within 1 %: {sum(e['max_abs_pct'] <= 1.0 for e in held.values())}/{len(held)} per plateau, "
          f"{sum(e['reference_rms_pct'] <= 1.0 for e in held.values())}/{len(held)} reference rms net of noise, "
          f"{sum(e['window_max_abs_pct'] <= 1.0 for e in held.values())}/{len(held)} per window; against the twin "
          f"worst {max(truth.values(), default=float('nan')):.2f} %")
    return [e["max_abs_pct"] for e in held.values()]


def _truth_errors(model_dir: Path, mode: str) -> dict[str, float]:
    """Max |error| [%] of the model at the held-out plateaus against the twin's noise-free steady state."""
    from dftwin.ddmodel import DDModel
    from dftwin.logs.train_from_log import _INPUTS
    from dftwin.operating_point import OperatingPoint
    from dftwin.twin import steady_state

    import json

    from dftwin.logs.coverage import COVERAGE_JSON, CoverageModel

    model = DDModel.load(model_dir)
    cov = CoverageModel(model, json.loads((model_dir / COVERAGE_JSON).read_text(encoding="utf-8")))
    w = pd.read_csv(model_dir / "steady_windows.csv")
    w = w[w["mode"] == (2 if mode == "gas" else 1)]
    pm = w[w["heldout"]].groupby("plateau").mean(numeric_only=True)
    # the held-out plateaus the table judges: inside the learned coverage (as the EDS judges)
    pm = pm[[cov.inside({c: float(r[c]) for c in _INPUTS})[0] for _, r in pm.iterrows()]]
    if pm.empty:
        return {}
    truth = steady_state([OperatingPoint(mode, float(ld)) for ld in pm["load"]])
    out: dict[str, float] = {}
    for i, (_, r) in enumerate(pm.iterrows()):
        pred, _ = model.predict_one({c: float(r[c]) for c in _INPUTS}, return_std=False)
        for o in model.outputs:
            t = float(np.asarray(truth[o])[i])
            if abs(t) > 1e-9:
                out[o] = max(out.get(o, 0.0), 100.0 * abs(pred[o] / t - 1.0))
    return out


if __name__ == "__main__":
    sys.exit(main())
