"""Measure the healthy process's own fast fluctuation per load: ``python -m dftwin.eds.measure_process_noise``.

The excess-noise test (:mod:`dftwin.eds.noise_check`) compares the variance of a reading's
4th differences with what the transmitter's class noise *and the healthy process's own
fluctuation at the 10 Hz cycle* give. The process part is not constant over the operating
range: in gas mode, near the load where the charge air and the exhaust receiver pressures
meet (the onset of valve-overlap scavenging, 22-27 % load on the twin), the scavenge flow's
ellipse law ``sqrt(1 - (p_er / p_ir)^2)`` has an unbounded slope, and the sub-millibar
pressure flicker the gas governor makes (acting on the speed pickup's noise) becomes a
+-0.05 kg/s flicker of the charge air mass flow (0.7 x its 0.056 kg/s class noise); at
10 % gas load the cylinder pressure flickers likewise (0.6 x its class).

This command runs healthy engines through the UDS loop with the campaign's realistic sensor
noise on every sensor (the loops react to it), over a grid of loads, both modes, the Table 2
corners, the Table 2 centre and the cold engine room (278.15 K, outside Table 2), and
prints per mode, load and sensor the largest over 10 s windows (5 s apart, after a 10 s
start) of ``rms(4th difference of the TRUE value) / sqrt(70)`` [signal unit] (the white-noise
equivalent std the test sees), over every condition and seed, times ``--margin``. The figures
above the flat ``[failure.noise.process_sigma]`` of ``data/eds.toml`` go into
``[failure.noise.process_sigma_by_load]``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

#: Loads of the grid [% MCR] (dense where the gas scavenging onset lies).
LOADS: tuple[float, ...] = (10.0, 12.5, 15.0, 17.5, 20.0, 21.0, 22.0, 23.0, 24.0, 25.0, 26.0, 27.0, 28.0, 30.0,
                            33.0, 36.0, 40.0, 50.0, 60.0, 75.0, 90.0, 100.0)

#: (ambient, coolant) temperatures [K]: Table 2 corners and centre, and the cold engine room.
CONDITIONS: tuple[tuple[float, float], ...] = ((298.1, 298.1), (298.1, 311.1), (318.1, 298.1), (318.1, 311.1),
                                               (308.1, 304.6), (278.15, 278.15))

#: Window of the statistic and the time between two windows [s]; start skipped [s].
WINDOW_S, HOP_S, SKIP_S = 10.0, 5.0, 10.0


def fluctuation(x: np.ndarray, dt: float) -> float:
    """Largest windowed white-noise-equivalent std of a record's 4th differences [signal unit].

    Parameters
    ----------
    x : ndarray
        The true value, one sample per ``dt`` [signal unit].
    dt : float
        Sample time [s].
    """
    r = (x[4:] - 4.0 * x[3:-1] + 6.0 * x[2:-2] - 4.0 * x[1:-3] + x[:-4]) / math.sqrt(70.0)
    n, h = int(round(WINDOW_S / dt)), int(round(HOP_S / dt))
    w = [float(np.sqrt(np.mean(r[i:i + n] ** 2))) for i in range(0, r.size - n + 1, h)]
    return max(w) if w else math.nan


def run_point(args) -> dict:
    """One healthy run; returns ``{mode, load, ambient, coolant, seed, <sensor>: fluctuation}``."""
    mode, load, (amb, cool), seed, duration = args
    from ..campaign.draw import NOISE_FRACTION, CampaignCase
    from ..campaign.run import _engine_ref, _model
    from ..uds.simulation import UnifiedDigitalSystem

    cond = {"ambient_temperature": amb, "air_cooler_coolant_temperature": cool, "gvu_gas_pressure": 5.96,
            "diesel_lhv": 42.6 if mode == "gas" else 44.0, "gas_lhv": 47.5 if mode == "gas" else 50.0}
    case = CampaignCase(id=f"P-{mode}-{load:g}-{amb:g}-{cool:g}-{seed}", family="healthy", desc="process noise",
                        mode=mode, load=load, conditions=cond, duration=duration,
                        truth={"kind": "healthy", "signals": [], "onset": None}, noise=True, seed=seed)
    eng = _engine_ref(None)
    res = UnifiedDigitalSystem(case.scenario(None), model=_model(eng), engine=eng).run(None, show_progress=False)
    cols = ["time", *res.columns]
    d = np.asarray(res.data)
    keep = d[:, 0] >= SKIP_S
    dt = float(np.median(np.diff(d[:, 0])))
    out = {"mode": mode, "load": load, "ambient": amb, "coolant": cool, "seed": seed,
           "detections": [(round(float(x["time"]), 1), x["signal"], x.get("classification"), x.get("kind"))
                          for x in res.summary.get("detections", [])]}
    for s in NOISE_FRACTION:
        if s in cols:
            out[s] = fluctuation(d[keep, cols.index(s)].astype(float), dt)
    return out


def table(rows: list[dict], margin: float) -> dict[str, dict[float, dict[str, float]]]:
    """``{mode: {load: {sensor: largest fluctuation x margin}}}`` over the rows [signal unit]."""
    out: dict[str, dict[float, dict[str, float]]] = {}
    for r in rows:
        cell = out.setdefault(r["mode"], {}).setdefault(float(r["load"]), {})
        for k, v in r.items():
            if k in ("mode", "load", "ambient", "coolant", "seed", "detections") or not isinstance(v, float) \
                    or not math.isfinite(v):
                continue
            cell[k] = max(cell.get(k, 0.0), margin * float(v))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default="gas,diesel")
    ap.add_argument("--seeds", type=int, default=2, help="runs per grid point (different noise)")
    ap.add_argument("--duration", type=float, default=60.0, help="engine time per run [s]")
    ap.add_argument("--margin", type=float, default=1.2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--loads", help="comma-separated loads [%% MCR] (default: LOADS)")
    ap.add_argument("--conditions", help="ambient/coolant pairs [K], e.g. 278.15/278.15,298.1/311.1 (default: CONDITIONS)")
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--rows", help="write one JSON row per run to this file")
    ap.add_argument("--from-rows", nargs="*", default=(), help="also (or only, with --no-run) rows of earlier runs")
    ap.add_argument("--no-run", action="store_true", help="only tabulate --from-rows")
    a = ap.parse_args(argv)
    loads = tuple(float(x) for x in a.loads.split(",")) if a.loads else LOADS
    conds = tuple(tuple(float(v) for v in c.split("/")) for c in a.conditions.split(",")) if a.conditions else CONDITIONS
    jobs = [(m, ld, c, 1000 * s + i, a.duration) for i, (m, ld, c, s) in
            enumerate(itertools.product(a.modes.split(","), loads, conds, range(a.first_seed, a.first_seed + a.seeds)))]
    rows = [json.loads(line) for f in a.from_rows for line in open(f) if line.strip()]
    sink = open(a.rows, "w") if a.rows and not a.no_run else None
    try:
        if not a.no_run:
            with ProcessPoolExecutor(max(1, a.workers)) as ex:
                for r in ex.map(run_point, jobs):
                    rows.append(r)
                    if sink:
                        sink.write(json.dumps(r) + "\n")
                        sink.flush()
    finally:
        if sink:
            sink.close()
    from .config import load_eds_config

    raw = load_eds_config().raw
    cls = raw["residuals"]["noise"]
    flat = raw["failure"]["noise"].get("process_sigma", {})
    tab = table(rows, a.margin)
    for mode, by_load in tab.items():
        print(f"# {mode}: largest fluctuation x {a.margin:g} [signal unit] (x class noise); * above the flat process_sigma")
        for s in cls:
            vals = [by_load[ld].get(s, math.nan) for ld in sorted(by_load)]
            mark = "*" if any(v > float(flat.get(s, 0.0)) for v in vals) else " "
            print(f"{mark} {s} = [{', '.join(f'{v:.4g}' for v in vals)}]  # x class "
                  f"{', '.join(f'{v / cls[s]:.2f}' for v in vals)}")
        print(f"# loads {sorted(by_load)}")
    healthy_calls = [(r["mode"], r["load"], r["ambient"], r["coolant"], r["detections"]) for r in rows if r["detections"]]
    print(f"# healthy runs with a detection: {len(healthy_calls)} of {len(rows)}", healthy_calls[:20])
    return 0


if __name__ == "__main__":
    sys.exit(main())
