"""Train the reference from a healthy log of varied operation and print the held-out error per output.

A healthy gas-mode (or diesel) run of `--hours` of engine time with a new demanded load every
`--plateau` s (seeded uniform draw in 30-100 %), campaign sensor noise on the transmitters,
written as a 1 s log of the built-in map, then `dftwin.logs.train_from_log` with whole
plateaus held out.

    python benchmarks/bench_train_from_log.py --hours 2 --mode gas --restarts 4
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--plateau", type=float, default=300.0)
    ap.add_argument("--mode", default="gas", choices=["gas", "diesel"])
    ap.add_argument("--restarts", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1)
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
    dur = a.hours * 3600.0
    n = int(dur // a.plateau)
    loads = np.round(rng.uniform(30.0, 100.0, n), 1)
    noise = {"engine_speed": 0.1, "brake_power": 17.5, "charge_air_pressure": 0.012, "turbocharger_speed": 28.0,
             "turbine_inlet_temperature": 2.3, "charge_air_mass_flow": 0.056, "max_cylinder_pressure": 0.72,
             "charge_air_temperature": 0.64, "turbine_outlet_temperature": 1.9, "turbine_inlet_pressure": 0.011}
    sc = Scenario(name="healthy-varied", duration=dur, operating_point=OperatingPoint(a.mode, float(loads[0])),
                  uds_enabled=False, faults=tuple(FaultSpec(s, "noise", v, 0.0) for s, v in noise.items()),
                  load_steps=tuple(LoadStep(a.plateau * i, float(ld)) for i, ld in enumerate(loads) if i), seed=a.seed)
    with tempfile.TemporaryDirectory() as td:
        base = Path(a.keep) if a.keep else Path(td)
        run = base / "run"
        t0 = time.perf_counter()
        if (run / "log.csv").is_file():
            log = run / "log.csv"
        else:
            run_scenario(sc, run, show_progress=False)
            log = write_log(run, "csv")
        t1 = time.perf_counter()
        cov = train_from_log(log, run / "tags.toml", base / "model", restarts=a.restarts, progress=False, force=True)
        t2 = time.perf_counter()
    md = cov["modes"]["2" if a.mode == "gas" else "1"]
    print(f"{a.hours:g} h {a.mode}, {n} plateaus: simulated in {t1 - t0:.0f} s, trained in {t2 - t1:.0f} s; "
          f"{md['windows']} training windows; {cov['holdout']}")
    held = cov["heldout"]["2" if a.mode == "gas" else "1"]
    for o, e in sorted(held.items(), key=lambda kv: -kv[1]["max_abs_pct"]):
        print(f"  {o:<28} held-out max {e['max_abs_pct']:6.2f} %  mean {e['mean_abs_pct']:6.2f} %  ({e['windows']} windows); "
              f"per plateau max {e['plateau_max_abs_pct']:5.2f} % ({e['plateaus']}); window scatter "
              f"{e['window_scatter_pct']:.2f} %")
    worst = max(e["max_abs_pct"] for e in held.values())
    print(f"worst {worst:.2f} %; outputs within 1 %: {sum(e['max_abs_pct'] <= 1.0 for e in held.values())}/{len(held)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
