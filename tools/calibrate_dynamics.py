"""Calibrate the governor / turbocharger dynamics to the paper's U-1 transient (issue #14, part 4).

Only dynamics that leave every settled operating point unchanged are searched:
the diesel governor gains (kp, ki, kd) and its speed-signal filter, the engine +
generator inertia, the turbocharger rotor inertia and the charge air receiver
volume. Each candidate is one column of a batch twin started from the settled
healthy state, so a whole grid runs at once.

Objective, from the paper (src/dftwin/data/paper_results.toml, case_U1) and the
class limits of the reference file ``[transient]``:

* U-1 (diesel 100 %, speed sensor gain 1.05 and boost sensor gain 0.90 from 10 s,
  UDS off, judged up to the paper's speed correction at 15 s): boost_max_drop
  0.17 (accepted 0.13-0.21); lambda in 10-11 s inside the paper's 2.2-3.9;
  the true speed does not undershoot the paper's ~5 % loss by much (lowest
  >= -8 % in 10-15 s) and lambda does not dip rich (>= 1.8 in 10-15 s; pre-fault
  2.14, the paper reports no dip);
* load steps +10 % from 50 % and 90 % (diesel): speed dip < 10 %, back within
  +-1 % within 5 s (hard constraints: a candidate that fails costs 1000 more).

cost = ((boost_max_drop - 0.17) / 0.04)^2 + (lambda 10-11 s outside [2.2, 3.9] / 0.5)^2
       + 0.1 * (worst load-step dip / 0.10)^2 + (speed below -8 % / 0.01)^2
       + (lambda below 1.8 in 10-15 s / 0.1)^2
       + (range of brake power, boost, T/C speed over 13-15 s beyond the EDS steady spread 0.015 / 0.015)^2

Usage::

    PYTHONPATH=src python tools/calibrate_dynamics.py            # the grid search
    PYTHONPATH=src python tools/calibrate_dynamics.py --check    # the shipped ecs.toml only
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from dftwin.operating_point import OperatingPoint
from dftwin.twin import EngineTwin
from dftwin.uds.warm_start import settled_twin
from dftwin.validation import load_reference

T_FAULT = 10.0      # s, paper U-1 fault time
T_CORRECT = 15.0    # s, paper's speed correction (end of the judged window)
BOOST_TARGET, BOOST_TOL = 0.17, 0.04
LAMBDA_BAND = (2.2, 3.9)  # paper; tests/test_twin_fidelity.py accepts 2.1-4.5 (issue #14)
SPEED_MIN = -0.08   # lowest true speed 10-15 s [fraction of the pre-fault speed]: the paper's engine runs ~5 % slow
#: EDS steady-state spread over its window (eds.toml [steady] spread): the engine must be this steady
#: over 13-15 s for the EDS to correct at the paper's 15 s
STEADY_SPREAD = 0.015
LAMBDA_FLOOR = 1.8  # lowest lambda 10-15 s [-]: the paper's 2.2-3.9 fluctuation has no rich dip (pre-fault 2.14)


def _batch_from(op: OperatingPoint, n: int) -> EngineTwin:
    """A batch of ``n`` twins, every one at the settled healthy state of ``op``."""
    one = settled_twin(op)
    snap = np.vstack([np.asarray(one.x, float), *[np.atleast_1d(p.integral)[None, :] for p in one._pids()]])
    tw = EngineTwin([op] * n)
    tw.restore(np.repeat(snap, n, axis=1))
    tw.time = 0.0
    return tw


def _apply(tw: EngineTwin, cand: list[dict], gas: bool = False) -> None:
    """Set per-column dynamics of the candidates on ``tw`` (arrays over the batch)."""
    gov = tw.ecs.governor
    pid = gov.pid[gas]
    pid.kp = np.array([c["kp"] for c in cand])
    pid.ki = np.array([c["ki"] for c in cand])
    pid.kd = np.array([c["kd"] for c in cand])
    pid.tf = np.array([c["derivative_filter"] for c in cand])
    gov.speed_filter[gas] = np.array([c["speed_filter"] for c in cand])
    gov._speed_filtered[gas] = None
    tw.plant.j_tc = np.array([c["tc_inertia"] for c in cand])
    tw.plant.inertia = np.array([c["engine_inertia"] for c in cand])
    tw.plant.v_ir = np.array([c["inlet_volume"] for c in cand])


def u1_figures(cand: list[dict], duration: float = T_CORRECT + 1.0) -> list[dict]:
    """U-1 figures of every candidate (twin only, faults on the readings, no UDS)."""
    tw = _batch_from(OperatingPoint("diesel", 100.0), len(cand))
    _apply(tw, cand)
    keys = ("charge_air_pressure", "lambda", "brake_power", "engine_speed", "turbocharger_speed")
    steps = int(round(duration / tw.dt))
    rec = {k: np.empty((steps, len(cand))) for k in keys}
    t = np.empty(steps)
    for k in range(steps):
        r = dict(tw.outputs)
        if tw.time >= T_FAULT - 1e-9:
            r["engine_speed"] = r["engine_speed"] * 1.05
            r["charge_air_pressure"] = r["charge_air_pressure"] * 0.90
        out = tw.step(r)
        t[k] = tw.time
        for name in keys:
            rec[name][k] = out[name]
    pre = (t > T_FAULT - 1.0) & (t < T_FAULT)
    win = (t >= T_FAULT) & (t <= T_CORRECT)
    late = (t >= T_CORRECT - 2.0) & (t <= T_CORRECT)
    w1 = (t >= T_FAULT) & (t <= T_FAULT + 1.0)
    res = []
    for j in range(len(cand)):
        b0 = rec["charge_air_pressure"][pre, j].mean()
        p0 = rec["brake_power"][pre, j].mean()
        n0 = rec["engine_speed"][pre, j].mean()
        res.append({
            "boost_max_drop": 1.0 - rec["charge_air_pressure"][win, j].min() / b0,
            "lambda_min": rec["lambda"][w1, j].min(), "lambda_max": rec["lambda"][w1, j].max(),
            "power_min": rec["brake_power"][win, j].min() / p0 - 1.0,
            "speed_drop_12_15": 1.0 - rec["engine_speed"][(t >= 12.0) & (t <= T_CORRECT), j].mean() / n0,
            "speed_min": rec["engine_speed"][win, j].min() / n0 - 1.0,
            "lambda_min_10_15": rec["lambda"][win, j].min(),
            # the EDS judges only on a steady engine (eds.toml [steady]): for the paper's 15 s correction
            # the key readings must be steady by ~13 s; largest relative range over 13-15 s of them
            "unsettled_13_15": max(float(np.ptp(rec[k][late, j]) / abs(rec[k][late, j].mean()))
                                   for k in ("brake_power", "charge_air_pressure", "turbocharger_speed")),
        })
    return res


def load_step_figures(cand: list[dict], gas: bool = False) -> list[dict]:
    """Worst speed dip and recovery time of +10 % steps from 50 % and 90 % for every candidate."""
    ref = load_reference()["transient"]
    out = [{"dip": 0.0, "recovery": 0.0} for _ in cand]
    for base in (50.0, 90.0):
        op = OperatingPoint("gas" if gas else "diesel", base)
        tw = _batch_from(op, len(cand))
        _apply(tw, cand, gas)
        n0 = tw.ecs.governor.setpoint
        rec = tw.run(1.0 + 15.0, load=lambda tt, b=base: b + (10.0 if tt >= 1.0 - 1e-9 else 0.0), record=("engine_speed",))
        t = rec["time"] - 1.0
        dev = rec["engine_speed"] / n0 - 1.0
        for j in range(len(cand)):
            o = np.abs(dev[:, j]) > ref["recovery_band"]
            out[j]["dip"] = max(out[j]["dip"], float(np.max(np.abs(dev[:, j]))))
            out[j]["recovery"] = max(out[j]["recovery"], float(t[o].max()) if o.any() else 0.0)
            out[j]["final"] = float(np.ptp(dev[t > 10.0, j]))
    for o in out:
        o["ok"] = o["dip"] < ref["frequency_deviation_max"] and o["recovery"] <= ref["recovery_time_max"]
    return out


def cost(u1: dict, ls: dict) -> float:
    """The objective (module docstring)."""
    lo, hi = LAMBDA_BAND
    lam_ex = max(0.0, lo - u1["lambda_min"]) + max(0.0, u1["lambda_max"] - hi)
    under = max(0.0, SPEED_MIN - u1["speed_min"])  # undershoot beyond the paper's ~5 % speed loss
    smoke = max(0.0, LAMBDA_FLOOR - u1["lambda_min_10_15"])  # the paper reports no lambda dip below its range
    unsettled = max(0.0, u1["unsettled_13_15"] - STEADY_SPREAD)  # not steady for the paper's correction time
    c = (((u1["boost_max_drop"] - BOOST_TARGET) / BOOST_TOL) ** 2 + (lam_ex / 0.5) ** 2 + 0.1 * (ls["dip"] / 0.10) ** 2
         + (under / 0.01) ** 2 + (smoke / 0.1) ** 2 + (unsettled / STEADY_SPREAD) ** 2)
    return c if ls["ok"] else c + 1e3


def shipped() -> dict:
    """The shipped diesel governor dynamics and T/C inertia."""
    from dftwin.control.tables import load_ecs_config
    from dftwin.engine.spec import EngineSpec

    d = load_ecs_config()["governor"]["diesel"]
    return {"kp": d["kp"], "ki": d["ki"], "kd": d["kd"], "derivative_filter": d.get("derivative_filter", 0.05),
            "speed_filter": d.get("speed_filter", 0.0), "tc_inertia": EngineSpec.load()["turbocharger"]["inertia"],
            "engine_inertia": EngineSpec.load()["engine"]["inertia"],
            "inlet_volume": EngineSpec.load()["receivers"]["inlet_volume"]}


def report(cand: list[dict], u1: list[dict], ls: list[dict], top: int | None = None) -> None:
    rows = sorted(range(len(cand)), key=lambda j: cost(u1[j], ls[j]))[:top]
    print(f"{'kp':>5} {'ki':>5} {'kd':>5} {'tf':>5} {'sf':>5} {'J_tc':>5} {'J_e':>6} {'V_ir':>4} | "
          f"{'boost_drop':>10} {'lambda 10-11 s':>14} "
          f"{'P_min':>6} {'n_min':>6} {'lam_lo':>6} {'unst':>5} | {'dip':>5} {'rec_s':>5} ok | cost")
    for j in rows:
        c, a, b = cand[j], u1[j], ls[j]
        print(f"{c['kp']:5.2f} {c['ki']:5.2f} {c['kd']:5.2f} {c['derivative_filter']:5.2f} {c['speed_filter']:5.2f} "
              f"{c['tc_inertia']:5.2f} {c['engine_inertia']:6.0f} {c['inlet_volume']:4.1f} | "
              f"{a['boost_max_drop']:10.3f} {a['lambda_min']:6.2f}-{a['lambda_max']:<7.2f} "
              f"{a['power_min']:6.2f} {a['speed_min']:6.3f} {a['lambda_min_10_15']:6.2f} {a['unsettled_13_15']:5.3f} | "
              f"{b['dip']:5.3f} {b['recovery']:5.2f} "
              f"{'y' if b['ok'] else 'n'}  | {cost(a, b):.3f}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="evaluate the shipped data only")
    ap.add_argument("--top", type=int, default=15)
    args = ap.parse_args(argv)
    print(__doc__.split("Usage::")[0].strip() + "\n")
    base = shipped()
    if args.check:
        cand = [base, base]  # a batch of one runs on the scalar namespace: two columns keep it an array
    else:
        # Physical bounds of the searched estimates (engine_9l50df.toml): engine + generator inertia
        # 8000-16000 kg m2 (reference file band; 16000 is excluded: it damps the gas governor so much that a
        # 0.5 s delayed speed reading no longer makes it hunt, tests/test_protection_loop.py), T/C rotor
        # 1.5-4 kg m2 (wheel-size estimate), charge air receiver 1.5-3 m3 (1.5-3 x the swept volume).
        # Earlier, wider grids (kp 3-12, ki 2-14, kd 0-0.3, speed filter 0-0.6 s, J_tc 1.5-6, J_e 12000-16000,
        # V_ir 1.5-3) all put the optimum at the highest engine inertia and the lowest T/C inertia and volume.
        grid = {
            "kp": [5.0, 6.0, 7.0, 8.0],
            "ki": [4.0, 6.0, 8.0],
            "kd": [0.0, 0.1, 0.2],
            "speed_filter": [0.1, 0.2, 0.3],
            "tc_inertia": [1.5, 1.8, 3.0],
            "engine_inertia": [12000.0, 14000.0],
            "inlet_volume": [1.5, 2.0, 3.0],
        }
        cand = [dict(base, **dict(zip(grid, v))) for v in itertools.product(*grid.values())]
    u1 = u1_figures(cand)
    ls = load_step_figures(cand)
    report(cand, u1, ls, None if args.check else args.top)


if __name__ == "__main__":
    main()
