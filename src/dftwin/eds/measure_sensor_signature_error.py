"""Measure the sensor signatures' own error off their grid: ``python -m dftwin.eds.measure_sensor_signature_error``.

The sensor signatures (``data/signatures/sensor.json``, :mod:`dftwin.eds.build_signatures`) are
simulated at the nominal Table 2 conditions and at five (diesel) or four (gas) loads. The closed
loop of a control sensor (engine speed -> governor, boost -> EWG and fuel limiter, gas manifold
pressure -> GVU) moves the engine to another operating point, and how every monitored parameter
answers there depends on the ambient and coolant temperatures and on the load between the grid
loads: NOx, for one, answers a speed change about twice as strongly at a hot corner as at nominal
conditions. The consistency test of the EDS (:func:`dftwin.eds.hypotheses.decide`) gives a sensor
hypothesis, per parameter ``i``, the 1-sigma signature error

    max(signature_error x |pred_i|,  eps_i x max_j |pred_j|)

where ``eps_i`` (eds.toml ``[hypotheses.sensor_signature_error.<mode>.<sensor>]``) is what this
command measures: the twin is run with each control sensor in error by +-2, +-5 and +-8 % at the
held-out loads of :mod:`dftwin.eds.measure_signature_error` (27 % and midway between the grid
loads) and random Table 2 ambient and coolant temperatures (the corners' ranges), settled, the
size of the shipped signature fitted to the true relative deviations (least squares, as the EDS
without noise), and ``|rd_true_i - rd_fit_i| / max_j |rd_fit_j|`` collected per mode, sensor and
parameter. Printed: the 95th percentile per parameter (and the RMS). The size relative to the
signature's largest deviation (rather than to the parameter's own predicted deviation) covers the
parameters a signature predicts near zero but the engine moves off the grid.
"""

from __future__ import annotations

import argparse

import numpy as np

#: Held-out loads [% MCR] (those of measure_signature_error: 27 % and midway between grid loads).
LOADS = {"diesel": (27.0, 31.25, 43.75, 56.25, 68.75, 81.25, 93.75),
         "gas": (27.0, 31.25, 43.75, 56.25, 68.75, 81.25, 93.75)}
#: Sensor errors simulated [fraction of the reading] (the campaign draws biases of 2-8 %).
SIZES = (-0.08, -0.05, -0.02, 0.02, 0.05, 0.08)
#: Random conditions drawn per load.
DRAWS = 2


def measure(seed: int = 1, max_time: float = 400.0, verbose: bool = True) -> dict:
    """Per mode, control sensor and monitored parameter: (rms, p95, n) of the relative error [-].

    Returns
    -------
    dict
        ``{mode: {sensor: {parameter: (rms, p95, n)}}}``.
    """
    from ..faults.build_degradation_signatures import CONDITIONS
    from ..operating_point import OperatingPoint
    from ..signals import MONITORED
    from ..twin import EngineTwin
    from ..uds.warm_start import warm_start
    from .build_signatures import CONTROL_SENSORS, _INACTIVE, _settle, _view, candidate_sensors
    from .hypotheses import _response, segment_fit
    from .signatures import load_signature_doc, read_signatures

    rng = np.random.default_rng(seed)
    ca, cb = CONDITIONS
    rows = []  # (mode, load, cond, sensor or None, size, index of the healthy row)
    for mode, loads in LOADS.items():
        for load in loads:
            for _ in range(DRAWS):
                cond = {ca: float(rng.uniform(*CONDITIONS[ca])), cb: float(rng.uniform(*CONDITIONS[cb]))}
                ih = len(rows)
                rows.append((mode, load, cond, None, 0.0, ih))
                for s in CONTROL_SENSORS:
                    if s in candidate_sensors(mode):
                        for z in SIZES:
                            rows.append((mode, load, cond, s, z, ih))
    tw = EngineTwin([OperatingPoint(m, ld, **c) for m, ld, c, *_ in rows])
    warm_start(tw)
    tw.settle(max_time=max_time, tolerance=1e-6)
    gains = {s: np.array([1.0 + z if sens == s else 1.0 for _, _, _, sens, z, _ in rows]) for s in CONTROL_SENSORS}
    ok = _settle(tw, gains, max_time, 1e-6)
    true = {k: np.asarray(v, float) for k, v in tw.outputs.items()}
    axis = list(MONITORED)
    sets = load_signature_doc(read_signatures("sensor"), axis, "data/signatures/sensor.json")
    vals: dict[str, dict[str, dict[str, list[float]]]] = {}
    for j, (mode, load, cond, sens, _z, ih) in enumerate(rows):
        if sens is None or not ok[j] or not ok[ih]:
            continue
        healthy = _view(true, None, np.ones(tw.batch))[:, ih]
        faulty = _view(true, sens, gains[sens])[:, j]
        with np.errstate(all="ignore"):
            rd = np.where(np.abs(healthy) > 1e-9, faulty / healthy - 1.0, 0.0)
        act = np.array([p not in _INACTIVE[mode] for p in axis])
        s = sets[mode]
        sizes, sig = s.at(load, cond)[s.names.index(sens)]
        scale = 1e-3
        th, _, _ = segment_fit(rd[act] / scale, sizes, sig[:, act] / scale)
        pred = _response(sizes, sig, th)
        big = float(np.max(np.abs(pred[act])))
        if big <= 0.0:
            continue
        for i in np.flatnonzero(act):
            vals.setdefault(mode, {}).setdefault(sens, {}).setdefault(axis[i], []).append(abs(rd[i] - pred[i]) / big)
    out: dict = {}
    for mode, per in vals.items():
        for sens, pp in per.items():
            for p, v in pp.items():
                a = np.asarray(v, float)
                out.setdefault(mode, {}).setdefault(sens, {})[p] = (float(np.sqrt(np.mean(a ** 2))),
                                                                    float(np.percentile(a, 95)), a.size)
    if verbose:
        print(f"{int(np.count_nonzero(~ok))} of {tw.batch} engines not settled (left out)")
        print("sensor signature error |rd_true - rd_fit| / max |rd_fit|, per parameter")
        print(f"{'mode':7s} {'sensor':22s} {'parameter':28s} {'rms':>7s} {'p95':>7s} {'n':>4s}")
        for mode, per in out.items():
            for sens, pp in per.items():
                for p, (rms, p95, n) in pp.items():
                    print(f"{mode:7s} {sens:22s} {p:28s} {rms:7.3f} {p95:7.3f} {n:4d}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dftwin.eds.measure_sensor_signature_error",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    measure(a.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
