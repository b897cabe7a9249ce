"""Measure the degradation signatures' own error off their grid: ``python -m dftwin.eds.measure_signature_error``.

The consistency test of the EDS (``eds.hypotheses.decide``) adds, per monitored
parameter, ``(eps_c x predicted RD)^2`` to the residual covariance of a
degradation hypothesis: ``eps_c`` is how far the shipped signature of component
``c`` (``data/signatures/degradation.json``: a grid of loads, severities and the
four Table 2 corners, interpolated) is from the twin's true closed-loop response
at points *not* on that grid. This command degrades the twin at held-out loads
(the midpoints between the grid's loads and midpoints, and 27 %), random Table 2
conditions inside the corners, held-out severities (0.75, 1.5 and 3 times the
reference, capped at ``max_severity``, and the ends and geometric middle of the
campaign's severity range ``campaign_range``) and, for the per-cylinder components, 1-3
affected cylinders (the campaign's draw), settles it, fits the severity
of the component's own signature to the true response (least squares on the
relative deviations, as the EDS does without noise) and prints per mode and
component the RMS and the 95th percentile of ``|rd_true - rd_fit| / |rd_fit|``
over the parameters whose fitted deviation is at least ``--floor`` (default
0.5 %, below that the sensor noise and the model error dominate the
covariance). ``data/eds.toml [hypotheses.signature_error]`` holds the larger of
the two modes' 95th percentiles, rounded up.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

#: Held-out loads [% MCR]: midway between the grid loads of build_degradation_signatures.LOADS, and
#: 27 % (the campaign draws degradations at 25-100 %).
LOADS = {"diesel": (27.0, 31.25, 43.75, 56.25, 68.75, 81.25, 93.75),
         "gas": (27.0, 31.25, 43.75, 56.25, 68.75, 81.25, 93.75)}
#: Cylinders affected, for the per-cylinder components (the campaign draws 1-3).
CYLINDERS = (1, 2, 3)


#: Held-out severities as multiples of the reference severity (capped at ``max_severity``).
FRACTIONS = (0.75, 1.5, 3.0)


def _severities(component: str) -> tuple[float, ...]:
    """Severities measured [-]: :data:`FRACTIONS` of the reference, and the ends and the geometric
    middle of the campaign's severity range of ``component``."""
    from ..campaign.draw import severity_range
    from ..faults.degradation import component_info

    info = component_info(component)
    ref, top = float(info["reference_severity"]), float(info["max_severity"])
    lo, hi = severity_range(component)
    return tuple(sorted({round(min(f * ref, top), 6) for f in FRACTIONS} | {lo, round(float(np.sqrt(lo * hi)), 6), hi}))


def measure(seed: int = 1, floor: float = 0.005, max_time: float = 400.0, verbose: bool = True) -> dict:
    """Signature error per mode and component.

    Returns
    -------
    dict
        ``{mode: {component: (rms, p95, n_values)}}`` of the relative error [-].
    """
    from ..faults.build_degradation_signatures import CONDITIONS, _rd, _settle
    from ..faults.degradation import CYLINDER_COMPONENTS, components, plant_health
    from ..operating_point import OperatingPoint
    from ..signals import MONITORED
    from ..twin import EngineTwin
    from ..uds.warm_start import warm_start
    from .hypotheses import segment_fit
    from .signatures import load_signature_doc, read_signatures

    rng = np.random.default_rng(seed)
    comps = components()
    ca, cb = CONDITIONS
    rows = []  # (mode, load, cond dict, component or None, severity, index of healthy row, cylinders)
    for mode, loads in LOADS.items():
        for load in loads:
            cond = {ca: float(rng.uniform(*CONDITIONS[ca])), cb: float(rng.uniform(*CONDITIONS[cb]))}
            ih = len(rows)
            rows.append((mode, load, cond, None, 0.0, ih, 1))
            for comp in comps:
                for sev in _severities(comp):
                    for n_cyl in (CYLINDERS if comp in CYLINDER_COMPONENTS else (1,)):
                        rows.append((mode, load, cond, comp, sev, ih, n_cyl))
    tw = EngineTwin([OperatingPoint(m, ld, **c) for m, ld, c, *_ in rows])
    warm_start(tw)
    _settle(tw, None, max_time, 1e-8)
    specs = []
    for comp in comps:
        specs.append((comp, np.array([s if c == comp else 0.0 for _, _, _, c, s, _, _ in rows]),
                      np.array([float(k) for *_, k in rows])))
    tw.plant.health = plant_health(specs)
    _settle(tw, None, max_time, 1e-8)
    values = np.array([np.asarray(tw.outputs[k], float) for k in MONITORED])
    axis = list(MONITORED)
    sets = load_signature_doc(read_signatures("degradation"), axis, "data/signatures/degradation.json")
    ratios: dict[str, dict[str, list[float]]] = {}
    for i, (mode, load, cond, comp, _sev, ih, _) in enumerate(rows):
        if comp is None:
            continue
        true = _rd(values[:, i], values[:, ih])
        s = sets[mode]
        sizes, rd = s.at(load, cond)[s.names.index(comp)]
        scale = 1e-3  # unweighted least squares (any common scale)
        th, _, _ = segment_fit(true / scale, sizes, rd / scale)
        from .hypotheses import _response

        pred = _response(sizes, rd, th)
        sig = np.abs(pred) >= floor
        ratios.setdefault(mode, {}).setdefault(comp, []).extend(
            (np.abs(true[sig] - pred[sig]) / np.abs(pred[sig])).tolist())
    out: dict[str, dict[str, tuple[float, float, int]]] = {}
    for mode, per in ratios.items():
        for comp, v in per.items():
            a = np.asarray(v, float)
            out.setdefault(mode, {})[comp] = ((float(np.sqrt(np.mean(a ** 2))), float(np.percentile(a, 95)), a.size)
                                              if a.size else (0.0, 0.0, 0))
    if verbose:
        print(f"signature error |rd_true - rd_fit| / |rd_fit| on parameters with |rd_fit| >= {floor:.3f}")
        print(f"{'mode':8s} {'component':20s} {'rms':>7s} {'p95':>7s} {'n':>5s}")
        for mode, per in out.items():
            for comp, (rms, p95, n) in per.items():
                print(f"{mode:8s} {comp:20s} {rms:7.3f} {p95:7.3f} {n:5d}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dftwin.eds.measure_signature_error", description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--floor", type=float, default=0.005, help="smallest |fitted RD| counted [-] (default 0.005)")
    a = ap.parse_args(argv)
    if not 0.0 < a.floor < 1.0:
        print("measure_signature_error: --floor must be in (0, 1)", file=sys.stderr)
        return 2
    measure(a.seed, a.floor)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
