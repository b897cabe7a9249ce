"""Build the sensor-fault signatures of the EDS with the twin: ``python -m dftwin.eds.build_signatures``.

For every sensor the EDS may correct, per mode and per load of a grid, the
sensor's reading is given a relative error ``theta`` (a gain ``1 + theta``; an
offset ``o`` at a reading ``y`` is the same error ``theta = o / y`` at that
point) *in the closed loop*: the ECS acts on the faulty reading (engine speed
-> governor; boost -> EWG controller in gas mode and the fuel limiter; gas
manifold pressure -> GVU controller). The batch of engines is settled and the
relative deviation (RD) of every monitored parameter *as the EDS sees it* is
recorded against the healthy engine at the same load: corrected readings plus
the calculated parameters (``dftwin.uds.simulation.CALCULATED``: bmep, bsfc,
... follow the brake power reading, lambda the air mass flow reading).

A sensor the ECS does not read moves only its own reading and the calculated
parameters derived from it; its signature needs no simulation (the engine does
not move) and is written from the same formula.

Three signature sets are written: ``diesel``, ``gas`` and ``gas_ewg_imposed``
(gas mode with the EWG held at its healthy opening: the paper's U-2 test, in
which the boost controller loop is open).

Output: ``src/dftwin/data/signatures/sensor.json`` (schema ``dftwin-signatures/1``)::

    {"schema": "dftwin-signatures/1", "generated_by": ..., "twin_data_hash": ...,
     "parameters": [monitored names], "modes": {"gas": {"loads": [...],
       "hypotheses": {"<name>": {"kind": "sensor", "target": "<sensor>", "size": 0.01,
                                  "rd": [[rd per parameter] per load],
                                  "sizes": [...], "rd_by_size": [[[...]]]}}}}}

``rd`` is the signature at ``size`` (linear use: ``rd * theta / size``);
``rd_by_size[j][i_load][i_param]`` the RD at ``sizes[j]`` (the EDS uses these
secants where the response is not linear, e.g. the EWG at its stop). The
console prints the linearity check (RD at 5 % / 5 versus RD at 1 %).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..operating_point import OperatingPoint
from ..signals import MONITORED, SENSORS
from ..twin import EngineTwin
from ..uds.simulation import CALCULATED
from ..uds.warm_start import warm_start

SCHEMA = "dftwin-signatures/1"
GENERATED_BY = "python -m dftwin.eds.build_signatures"
#: Load grid [% MCR] per signature set. The EDS judges from 10 % load in both modes; in gas mode the
#: responses change fast below the scavenge onset (22-26 %: the EWG opening of the healthy engine steps
#: from ~40 % to 44 % there) and a boost or speed fault at 10-20 % moves the EWG 5-10x more than at 25 %,
#: so the low-load grid is finer (2.5 % steps). Near 10 % the twin's gas loop does not settle (a limit
#: cycle of the GVU / governor loop, 2.6 % peak to peak of brake power at 10 %, 0.1 % at 12.5 %): there
#: the response is taken against the cycle mean (``mean_time``), as the DD reference is.
LOADS = {"diesel": (10.0, 25.0, 50.0, 75.0, 100.0),
         "gas": (10.0, 12.5, 15.0, 17.5, 20.0, 22.5, 25.0, 50.0, 75.0, 100.0),
         "gas_ewg_imposed": (10.0, 12.5, 15.0, 17.5, 20.0, 22.5, 25.0, 50.0, 75.0, 100.0)}
#: After settling, every engine runs this long more and its outputs are averaged [s]: the cycle mean of an
#: engine on a limit cycle (a settled engine averages to its settled value).
MEAN_TIME = 30.0
#: Size of the stored linear signature [fraction].
SIZE = 0.01
#: Sizes of the secant table [fraction of the reading].
SIZES = (-0.10, -0.05, -0.02, -0.01, 0.01, 0.02, 0.05, 0.10)
#: Pairs simulated together on a grid (their loops interact: the EWG saturates), paper U-1/U-2.
PAIR = ("engine_speed", "charge_air_pressure")
PAIR_SIZES = ((-0.05, -0.02, -0.01, 0.0, 0.01, 0.02, 0.05), (-0.10, -0.05, -0.02, -0.01, 0.0, 0.01, 0.02, 0.05, 0.10))
#: Sensors the ECS reads (closed-loop signatures).
CONTROL_SENSORS = ("engine_speed", "charge_air_pressure", "gas_manifold_pressure")
#: Parameters not judged per mode (must agree with data/eds.toml [exclusion]).
_INACTIVE = {"diesel": ("waste_gate_opening", "gas_injection_duration", "gas_manifold_pressure"),
             "gas": ("diesel_rack_position",)}


def default_path() -> Path:
    """Where the shipped signature file lives (in the package data)."""
    return Path(__file__).resolve().parents[1] / "data" / "signatures" / "sensor.json"


def candidate_sensors(mode: str) -> list[str]:
    """Sensors with a signature in ``mode``: every transmitter the EDS may correct there."""
    out = []
    for s in SENSORS:
        if s in _INACTIVE[mode.split("_")[0]]:
            continue
        if s in MONITORED or s == "engine_speed":
            out.append(s)
    return out


def _view(true: dict[str, np.ndarray], sensor: str | None, gain: np.ndarray) -> np.ndarray:
    """Monitored parameters as the EDS sees them, shape (len(MONITORED), batch)."""
    rows = []
    for name in MONITORED:
        v = np.asarray(true[name], float).copy()
        if sensor is not None:
            if name == sensor:
                v = v * gain
            elif name in CALCULATED and CALCULATED[name][0] == sensor:
                v = v * gain ** CALCULATED[name][1]
        rows.append(v)
    return np.array(rows)


def _settle(tw: EngineTwin, gains: dict[str, np.ndarray], max_time: float, tol: float, window: float = 2.0) -> np.ndarray:
    """Run with the faulty readings until every engine is steady (:meth:`EngineTwin.settle`); True per engine that settled."""

    def faulty(outputs: dict) -> dict:
        r = dict(outputs)
        for s, g in gains.items():
            r[s] = np.asarray(outputs[s], float) * g
        return r

    tw.settle(max_time=max_time, tolerance=tol, window=window, readings=faulty)
    return np.asarray(tw.converged, bool).copy()


def _cycle_mean(tw: EngineTwin, gains: dict[str, np.ndarray], duration: float) -> dict[str, np.ndarray]:
    """Outputs of every engine averaged over ``duration`` s more with the faulty readings [output units]."""
    steps = max(1, int(round(duration / tw.dt)))

    def faulty(outputs: dict) -> dict:
        r = dict(outputs)
        for s, g in gains.items():
            r[s] = np.asarray(outputs[s], float) * g
        return r

    acc = {k: np.zeros(tw.batch) for k in tw.outputs}
    for _ in range(steps):
        tw.step(faulty(tw.outputs))
        for k in acc:
            acc[k] += np.asarray(tw.outputs[k], float).reshape(-1)
    return {k: v / steps for k, v in acc.items()}


def build(max_time: float = 400.0, tol: float = 1e-6, verbose: bool = True, loads: dict | None = None,
          mean_time: float = MEAN_TIME) -> dict:
    """Simulate every closed-loop signature in one batch and return the file content.

    ``loads`` (default :data:`LOADS`) gives the load grid per set; ``mean_time`` [s] the averaging
    after settling (0: the last state, as before the low-load grid).
    """
    from ..ddmodel.default import data_hash

    LOADS = loads or globals()["LOADS"]
    t0 = time.perf_counter()
    sets = tuple(st for st in ("diesel", "gas", "gas_ewg_imposed") if LOADS.get(st))
    rows: list[tuple[str, str | None, float, float]] = []   # (set, sensor or None, size, load)
    for st in sets:
        for load in LOADS[st]:
            rows.append((st, None, 0.0, load))
            for s in CONTROL_SENSORS:
                if s in candidate_sensors(st):
                    for z in SIZES:
                        rows.append((st, s, z, load))
    n_single = len(rows)
    pair_rows = []
    for st in (x for x in ("diesel", "gas") if x in sets):
        for load in LOADS[st]:
            for za in PAIR_SIZES[0]:
                for zb in PAIR_SIZES[1]:
                    pair_rows.append((st, za, zb, load))
    pts = [OperatingPoint("diesel" if st == "diesel" else "gas", load) for st, _, _, load in rows]
    pts += [OperatingPoint(st, load) for st, _, _, load in pair_rows]
    tw = EngineTwin(pts)
    warm_start(tw)
    # 1. healthy settle of every engine; the EWG opening of each healthy engine is the imposed one
    ok1 = tw.settle(max_time=max_time, tolerance=tol)
    ones = {s: np.ones(tw.batch) for s in CONTROL_SENSORS}
    ewg = (_cycle_mean(tw, ones, mean_time)["waste_gate_opening"] if mean_time > 0
           else np.asarray(tw.outputs["waste_gate_opening"], float).copy())
    imposed = np.full(tw.batch, np.nan)
    for j, (st, _, _, load) in enumerate(rows[:n_single]):
        if st == "gas_ewg_imposed":
            k = next(i for i, r in enumerate(rows) if r[0] == "gas" and r[1] is None and r[3] == load)
            imposed[j] = ewg[k]
    tw.ecs.waste_gate.imposed = imposed
    # 2. the faulty readings act on the ECS; settle again
    gains = {}
    for s in CONTROL_SENSORS:
        g = np.ones(tw.batch)
        for j, (_, sens, z, _) in enumerate(rows):
            if sens == s:
                g[j] = 1.0 + z
        for j, (_, za, zb, _) in enumerate(pair_rows):
            if s in PAIR:
                g[n_single + j] = 1.0 + (za if s == PAIR[0] else zb)
        gains[s] = g
    ok2 = _settle(tw, gains, max_time, tol)
    conv = bool(ok1 and np.all(ok2))
    unsettled = [f"{rows[j][0]} {rows[j][1]} {rows[j][2]:+.2f} at {rows[j][3]:g} %" if j < n_single else
                 "{0} {1} {3:+.2f} + {2} {4:+.2f} at {5:g} %".format(pair_rows[j - n_single][0], *PAIR,
                                                                   *pair_rows[j - n_single][1:])
                 for j in np.flatnonzero(~ok2)]
    true = {k: np.asarray(v, float) for k, v in tw.outputs.items()}
    if mean_time > 0:
        true = _cycle_mean(tw, gains, mean_time)
    if verbose:
        print(f"{tw.batch} engines settled in {time.perf_counter() - t0:.1f} s (converged: {conv})")
        for u in unsettled:
            print(f"  not settled to {tol:g}: {u}")

    out = {"schema": SCHEMA, "generated_by": GENERATED_BY, "twin_data_hash": data_hash(), "parameters": list(MONITORED),
           "size": SIZE, "sizes": list(SIZES), "modes": {}}
    lin = []
    for st in sets:
        loads = LOADS[st]
        mode_out = {"loads": list(loads), "hypotheses": {}}
        base_idx = [next(j for j, r in enumerate(rows) if r[0] == st and r[1] is None and r[3] == load) for load in loads]
        for s in candidate_sensors(st):
            by_size = []
            for z in SIZES:
                per_load = []
                for li, load in enumerate(loads):
                    b = base_idx[li]
                    healthy = _view(true, None, np.ones(tw.batch))[:, b]
                    if s in CONTROL_SENSORS:
                        j = next(i for i, r in enumerate(rows) if r[0] == st and r[1] == s and r[2] == z and r[3] == load)
                        g = np.ones(tw.batch)
                        g[j] = 1.0 + z
                        faulty = _view(true, s, g)[:, j]
                    else:  # the ECS does not read it: the engine does not move
                        g = np.ones(tw.batch)
                        g[b] = 1.0 + z
                        faulty = _view(true, s, g)[:, b]
                    with np.errstate(all="ignore"):
                        rd = np.where(np.abs(healthy) > 1e-9, faulty / healthy - 1.0, 0.0)
                    per_load.append([round(float(x), 7) for x in rd])
                by_size.append(per_load)
            i1 = SIZES.index(SIZE)
            i5 = SIZES.index(0.05)
            a = np.array(by_size[i1])
            b5 = np.array(by_size[i5]) / 5.0
            scale = max(float(np.max(np.abs(a))), 1e-12)
            lin.append((st, s, float(np.max(np.abs(b5 - a))) / scale))
            mode_out["hypotheses"][s] = {"kind": "sensor", "target": s, "size": SIZE, "rd": by_size[i1],
                                         "sizes": list(SIZES), "rd_by_size": by_size}
        mode_out["ewg_opening"] = [round(float(ewg[base_idx[li]]), 4) for li in range(len(loads))] if st != "diesel" else None
        out["modes"][st] = mode_out
    # the pair grids: rd[i_load][i_a][i_b][param] against the healthy engine at the load
    for st in (x for x in ("diesel", "gas") if x in sets):
        grid = []
        for load in LOADS[st]:
            b = next(j for j, r in enumerate(rows) if r[0] == st and r[1] is None and r[3] == load)
            healthy = _view(true, None, np.ones(tw.batch))[:, b]
            per_a = []
            for za in PAIR_SIZES[0]:
                per_b = []
                for zb in PAIR_SIZES[1]:
                    j = n_single + pair_rows.index((st, za, zb, load))
                    v = _view(true, PAIR[1], np.where(np.arange(tw.batch) == j, 1.0 + zb, 1.0))[:, j]
                    with np.errstate(all="ignore"):
                        rd = np.where(np.abs(healthy) > 1e-9, v / healthy - 1.0, 0.0)
                    per_b.append([round(float(x), 7) for x in rd])
                per_a.append(per_b)
            grid.append(per_a)
        out["modes"][st]["pairs"] = {"+".join(PAIR): {"kind": "sensor_pair", "targets": list(PAIR),
                                                      "sizes": [list(PAIR_SIZES[0]), list(PAIR_SIZES[1])], "rd": grid}}
    out["converged"] = conv
    out["not_settled"] = unsettled
    out["linearity"] = {f"{st}:{s}": round(v, 4) for st, s, v in lin}
    if verbose:
        print("linearity (max |RD(5 %)/5 - RD(1 %)| / max |RD(1 %)|):")
        for st, s, v in lin:
            if s in CONTROL_SENSORS:
                print(f"  {st:16s} {s:24s} {v * 100:6.1f} %")
    return out


def write(doc: dict, path: Path) -> Path:
    """Write the signature file (compact rows, stable key order)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, sort_keys=False) + "\n")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output file (default: the package's data/signatures/sensor.json)")
    args = ap.parse_args(argv)
    path = Path(args.out) if args.out else default_path()
    doc = build()
    write(doc, path)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

