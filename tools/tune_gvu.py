"""Ziegler-Nichols tuning of the GVU gas-pressure controller, measured on the twin.

Closed-loop ultimate-gain method (Ziegler & Nichols 1942; as in Leigh 2004 and
Graf 2016, cited by the paper): with the GVU controller proportional only, the
gain is raised until the gas manifold pressure oscillates with constant
amplitude after a small setpoint step; that gain is Ku and the oscillation
period Tu. The PI rule is then Kp = 0.45 Ku, Ti = Tu / 1.2
(:func:`dftwin.control.gvu.ziegler_nichols_pi`).

Run: ``python tools/tune_gvu.py [--load 100]``; copy Ku and Tu into
``[gvu]`` of ``data/ecs.toml``.
"""

from __future__ import annotations

import argparse

import numpy as np

from dftwin.operating_point import OperatingPoint


def _response(kp: float, load: float, duration: float = 20.0, step: float = 0.002):
    """Gas manifold pressure after a setpoint step with a P-only GVU controller of gain ``kp``."""
    from dftwin.twin import EngineTwin
    from dftwin.uds.warm_start import warm_start

    tw = EngineTwin([OperatingPoint("gas", load)])
    warm_start(tw)
    tw.settle(max_time=120.0)
    pid = tw.ecs.gvu.pid
    bias = float(pid.integral)  # the valve position that holds the pressure
    pid.kp, pid.ki = kp, 0.0
    pid.reset(bias, 0.0)
    table = tw.ecs.gvu.table
    table._ys = [y + step for y in table._ys]  # setpoint step of +step bar
    rec = tw.run(duration, record=["gas_manifold_pressure"])
    return rec["time"], rec["gas_manifold_pressure"][:, 0]


def _decay(t, p) -> tuple[float, float]:
    """Amplitude ratio of successive peaks (>1 growing) and the mean period [s]."""
    x = p - np.mean(p[len(p) // 2:])
    peaks = [i for i in range(1, len(x) - 1) if x[i] > x[i - 1] and x[i] >= x[i + 1] and x[i] > 0]
    if len(peaks) < 3:
        return 0.0, float("nan")
    amps = x[peaks]
    ratio = float(np.exp(np.mean(np.diff(np.log(np.maximum(amps, 1e-12))))))
    period = float(np.mean(np.diff(t[peaks])))
    return ratio, period


def ultimate_gain(load: float = 100.0, low: float = 10.0, high: float = 1.0e5, iterations: int = 16) -> tuple[float, float]:
    """Bisect (in log) for the P gain giving sustained oscillation: returns (Ku [%/bar], Tu [s])."""
    period = float("nan")
    for _ in range(iterations):
        k = float(np.sqrt(low * high))
        ratio, per = _decay(*_response(k, load))
        if ratio >= 0.97:  # sustained (a saturating valve bounds the growth)
            high, period = k, per
        else:
            low = k
            if np.isfinite(per):
                period = per
    return float(np.sqrt(low * high)), period


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--load", type=float, default=100.0, help="gas-mode load [%%] (default 100)")
    args = ap.parse_args()
    ku, tu = ultimate_gain(args.load)
    from dftwin.control.gvu import ziegler_nichols_pi

    kp, ki = ziegler_nichols_pi(ku, tu)
    print(f"ultimate gain Ku = {ku:.4g} % valve/bar, ultimate period Tu = {tu:.4g} s at {args.load:g} % gas load")
    print(f"Ziegler-Nichols PI: Kp = {kp:.4g} %/bar, Ti = {tu / 1.2:.4g} s (Ki = {ki:.4g} %/(bar s))")


if __name__ == "__main__":
    main()
