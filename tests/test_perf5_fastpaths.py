"""The steady-cycle fast paths of issue 8 (round 5) are taken when they should be, and agree with the plain code.

Speed is measured by ``benchmarks/bench_eds.py``, never here. These tests check properties that
the speed depends on and that a later change could silently lose (the fast path never taken
again: the same results, twice the time), and exactness where a path is new:

- the steady-state proof against the two-block bounds (:meth:`SteadyDetector._provably_steady`)
  proves a noisy steady window without the plain reductions in nearly every cycle, and never
  claims a window the plain test rejects;
- the failure checks' quiet cycle (one bytes comparison) is taken when some readings are
  constant (calculated values, a closed valve) and the others noisy;
- the lazily formed active mask equals the eager one;
- the actuator check's shortcut gives the events of the full check.
"""

from __future__ import annotations

import math

import numpy as np

from dftwin.eds import EngineDiagnostics
from dftwin.eds.config import load_eds_config
from dftwin.eds.failures import ActuatorMonitor, SensorFailureDetector
from dftwin.eds.steady import SteadyDetector

from eds_helpers import FakeModel, conditions


def _steady_detector():
    cfg = load_eds_config()
    keys = cfg.steady_keys
    k = max(1, round(cfg.steady_window / cfg.cycle))
    spreads = [cfg.steady_spread_overrides.get(key, cfg.steady_spread) for key in keys]
    scales = [cfg.steady_scale.get(key, 0.0) for key in keys]
    return SteadyDetector(k, spreads, cfg.load_tolerance, keys, scales), k


def test_steady_proof_holds_on_a_noisy_steady_window():
    det, k = _steady_detector()
    rng = np.random.default_rng(5)
    level = np.array([8775.0, 514.0, 3.9, 13800.0, 9.2])[: len(det.keys)]
    proved = plain = 0
    calls = []
    orig = det._provably_steady

    def counted(j, keys):
        got = orig(j, keys)
        calls.append(got)
        return got

    det._provably_steady = counted
    with np.errstate(all="ignore"):
        for i in range(5 * k):
            x = level * (1.0 + 2e-4 * rng.standard_normal(level.size))  # moving-averaged noise: small spread
            steady = det.update(0.1 * i, 100.0, 2, x)
            if i >= k:
                assert steady
                proved += calls[-1]
                plain += not calls[-1]
    assert proved >= 0.95 * (proved + plain)  # the plain reductions in at most 5 % of the cycles


def test_steady_proof_never_claims_what_the_plain_test_rejects():
    det, k = _steady_detector()
    rng = np.random.default_rng(6)
    level = np.array([8775.0, 514.0, 3.9, 13800.0, 9.2])[: len(det.keys)]
    thr = np.asarray(det.spread)
    n_proved = n_rejected = 0
    with np.errstate(all="ignore"):
        for i in range(8 * k):
            # spreads around the thresholds: the noise amplitude changes every half window (some windows
            # pass, some not; at the edges the bounds' proof fails and the plain test decides)
            if i % (k // 2) == 0:
                amp = rng.choice([0.02, 0.08, 0.15, 0.3])
            x = level * (1.0 + thr * amp * rng.standard_normal(level.size))
            j = det.buf.pos
            det.buf.push(x)
            proved = det._provably_steady(j, x)
            if det.buf.full:
                d = det.buf.data
                spread = (d.max(axis=0) - d.min(axis=0)) / np.fmax(np.abs(d.sum(axis=0) * det._inv), det.scale)
                rejected = bool(np.any(spread > det.spread))
                assert not (proved and rejected), i
                n_proved += proved
                n_rejected += rejected
    assert n_proved > 50 and n_rejected > 50  # both outcomes, many times


def test_failure_checks_quiet_cycle_with_constant_readings():
    cfg = load_eds_config()
    eds = EngineDiagnostics(FakeModel())
    names = eds.names
    det = SensorFailureDetector(names, cfg)
    rng = np.random.default_rng(7)
    n = len(names)
    from dftwin.signals import SIGNALS

    lo = np.array([SIGNALS[nm].range[0] if nm in SIGNALS and SIGNALS[nm].range else 0.0 for nm in names])
    hi = np.array([SIGNALS[nm].range[1] if nm in SIGNALS and SIGNALS[nm].range else 1.0 for nm in names])
    base = lo + 0.5 * (hi - lo)
    noisy = np.arange(n) % 2 == 0  # half the readings noisy, half exactly constant
    ref = base.copy()
    ck = eds._mode_active[2]
    full = 0
    orig = det._constant_readings

    def counted(*a):
        nonlocal full
        full += 1
        return orig(*a)

    det._constant_readings = counted
    with np.errstate(all="ignore"):
        for i in range(2000):
            v = base + noisy * (hi - lo) * 1e-4 * rng.standard_normal(n)
            assert det.update(0.1 * i, v, None, ref, ck).size == 0
    # the full constant-reading tests only at the noise blocks' ends and the first cycles
    assert full <= 2000 / det.frozen_cycles + 5


def test_lazy_active_mask_equals_the_eager_one():
    eds = EngineDiagnostics(FakeModel())
    rng = np.random.default_rng(8)
    from eds_helpers import HEALTHY

    for i in range(200):
        r = {k: v * (1.0 + 1e-3 * rng.standard_normal()) for k, v in HEALTHY[1].items()}
        r["engine_speed"] = 514.0 * (1.0 + 1e-3 * rng.standard_normal())
        eds.update(0.1 * i, r, conditions(1), {})
        eager = eds._base_active & np.isfinite(eds._ec)
        if eds._fail._any_failed:
            eager &= eds._fail.failed == 0
        assert np.array_equal(eds._active, eager)


def test_actuator_shortcut_gives_the_full_checks_events():
    cfg = load_eds_config()
    fast = ActuatorMonitor(cfg)

    class Full(ActuatorMonitor):  # the check without the shortcut (every branch taken as written)
        def update(self, t, actuators, imposed):
            out = []
            for name, pair in actuators.items():
                cmd, act = float(pair[0]), float(pair[1])
                if name in imposed:
                    cmd = float(imposed[name])
                if not (math.isfinite(cmd) and math.isfinite(act)):
                    continue
                thr, resp = self.cfg.actuator_overrides.get(name, (self.cfg.actuator_threshold,
                                                                   self.cfg.actuator_response_time))
                err = act - cmd
                if abs(err) > thr:
                    self.good_since.pop(name, None)
                    s = self.since.setdefault(name, t)
                    if name not in self.faulty and t - s > resp - 1e-9:
                        self.faulty[name] = err
                        out.append((name, True, err))
                else:
                    self.since.pop(name, None)
                    if name in self.faulty:
                        g = self.good_since.setdefault(name, t)
                        if t - g >= self.cfg.actuator_hold - 1e-9:
                            del self.faulty[name]
                            self.good_since.pop(name, None)
                            out.append((name, False, err))
            return out

    full = Full(cfg)
    rng = np.random.default_rng(9)
    stuck = {}
    n_events = 0
    for i in range(3000):
        t = 0.1 * i
        acts = {}
        for name in ("fuel_rack", "waste_gate_valve", "gvu_valve"):
            cmd = 50.0 + 5.0 * math.sin(0.01 * i)
            if rng.random() < 0.01:
                stuck[name] = not stuck.get(name, False)
            act = cmd + (20.0 if stuck.get(name) else 0.1 * rng.standard_normal())
            if rng.random() < 0.005:
                act = rng.choice([math.nan, math.inf])
            acts[name] = (cmd, act)
        imposed = {"waste_gate_valve": 60.0} if 1000 <= i < 1400 else {}
        a = fast.update(t, acts, imposed)
        b = full.update(t, acts, imposed)
        assert a == b, t
        assert fast.since == full.since and fast.faulty == full.faulty and fast.good_since == full.good_since
        n_events += len(a)
    assert n_events > 10
