"""The EDS judges and corrects from 10 % load in both modes (issue #8 low_load, #14 part 3).

Three things made the low-load gas runs fail (campaign seed 2026, low_load family):

* no gas signatures below 25 %: a boost fault at 10-20 % opens the EWG 2-3x more than at 25 % and
  leaves no NOx trace, so the 25 % pattern explained nothing (C2026-0590, 0644: "unexplained";
  C2026-0662 speed -7.5 % unexplained; C2026-0914 speed +7.3 % read as a hunting boost sensor);
* the steady gate tripped on transmitter noise (absolute) at low load, and the EWG test of a
  boost sensor timed out waiting for a steady window;
* (diesel 16-23 %, gas 21-27 %, the scavenge onset: see docs/ddmodel.md "Low load").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dftwin.eds.build_signatures import LOADS
from dftwin.eds.config import load_eds_config, steady_noise_scale
from dftwin.eds.signatures import load_shipped, read_signatures
from dftwin.eds.steady import SteadyDetector
from dftwin.signals import MONITORED


def test_gas_signatures_start_at_10_pct_load_on_a_fine_grid():
    doc = read_signatures("sensor")
    for st in ("gas", "gas_ewg_imposed"):
        loads = doc["modes"][st]["loads"]
        assert loads == list(LOADS[st])
        assert loads[0] == 10.0
        low = [x for x in loads if x <= 25.0]
        assert max(np.diff(low)) <= 2.5 + 1e-9
    assert doc["modes"]["diesel"]["loads"][0] == 10.0


def test_low_load_gas_boost_signature_is_not_the_25_pct_one():
    """The EWG response of a +5 % boost reading at 15 % gas load is twice the one at 25 % (measured)."""
    doc = read_signatures("sensor")
    g = doc["modes"]["gas"]
    h = g["hypotheses"]["charge_air_pressure"]
    P = doc["parameters"]
    z = h["sizes"].index(0.05)
    ewg = P.index("waste_gate_opening")
    at = {ld: h["rd_by_size"][z][i][ewg] for i, ld in enumerate(g["loads"])}
    assert at[15.0] > 1.8 * at[25.0] > 0.0
    # the shipped loader reads the grid
    sets, _ = load_shipped(list(MONITORED))
    gas = sets["gas"][0] if isinstance(sets["gas"], list) else sets["gas"]
    assert gas.loads[0] == 10.0


def test_steady_noise_scale_formula():
    raw = {"residuals": {"noise": {"brake_power": 3.0, "engine_speed": 0.1}},
           "failure": {"noise": {"process_sigma": {"brake_power": 4.0}}}}
    out = steady_noise_scale(raw, ["brake_power", "engine_speed", "charge_air_pressure"], 7.0, 25,
                             {"brake_power": 0.01, "engine_speed": 0.02, "charge_air_pressure": 0.01}, "test")
    assert out["brake_power"] == pytest.approx(7.0 * 5.0 / 5.0 / 0.01)
    assert out["engine_speed"] == pytest.approx(7.0 * 0.1 / 5.0 / 0.02)
    assert "charge_air_pressure" not in out  # no class noise: no scale


def test_shipped_scales_cover_the_noise_and_keep_the_override():
    cfg = load_eds_config()
    assert cfg.steady_noise_z == 7.0
    assert cfg.steady_scale["waste_gate_opening"] == 10.0  # the hand scale of the EWG stays
    off = load_eds_config({"steady": {"noise_z": 0.0}})
    assert "brake_power" not in off.steady_scale


def _detector(cfg):
    keys = cfg.steady_keys
    spreads = [cfg.steady_spread_overrides.get(k, cfg.steady_spread) for k in keys]
    n = round(cfg.steady_window / cfg.cycle)
    return SteadyDetector(n, spreads, cfg.load_tolerance, keys, [cfg.steady_scale.get(k, 0.0) for k in keys])


def _run(cfg, level, noise, drift_per_s=None, seconds=120.0, seed=0):
    """Fraction of cycles judged steady for key readings ``level`` + white ``noise`` (1 s moving average)."""
    rng = np.random.default_rng(seed)
    keys = cfg.steady_keys
    det = _detector(cfg)
    n_ma = round(cfg.average_window / cfg.cycle)
    n = int(seconds / cfg.cycle)
    raw = level[None, :] + noise[None, :] * rng.standard_normal((n + n_ma, len(keys)))
    if drift_per_s is not None:
        raw = raw + drift_per_s[None, :] * (np.arange(n + n_ma) * cfg.cycle)[:, None]
    ma = np.cumsum(raw, axis=0)
    ma = (ma[n_ma:] - ma[:-n_ma]) / n_ma
    steady = [det.update(i * cfg.cycle, 15.0, 2, ma[i]) for i in range(n)]
    return float(np.mean(steady[60:]))


def _gas_15_pct(cfg):
    """Key readings of the healthy gas engine at 15 % load (twin) and their campaign noise."""
    level = {"brake_power": 1316.0, "engine_speed": 514.0, "charge_air_pressure": 1.208,
             "turbocharger_speed": 4161.0, "waste_gate_opening": 39.66}
    noise = cfg.raw["residuals"]["noise"]
    proc = cfg.raw["failure"]["noise"]["process_sigma"]
    sig = {k: math.hypot(noise.get(k, 0.0), proc.get(k, 0.0)) for k in level}
    return (np.array([level[k] for k in cfg.steady_keys]), np.array([sig[k] for k in cfg.steady_keys]))


def test_noisy_steady_engine_at_15_pct_gas_is_steady():
    cfg = load_eds_config()
    level, noise = _gas_15_pct(cfg)
    assert _run(cfg, level, noise) > 0.99
    # without the noise scale the same engine is seldom steady (the failure of campaign seed 2026)
    off = load_eds_config({"steady": {"noise_z": 0.0}})
    assert _run(off, level, noise) < 0.5


def test_a_ramp_beyond_the_noise_is_still_a_transient():
    """A ramp moving a key twice its noise allowance over the window is not steady.

    Brake power: allowance 7 x 51 kW / sqrt 10 = 113 kW; 6 %/s at 15 % load is 229 kW over the 2.9 s
    the window spans. (A slower brake-power ramp passes the gate at low load: the demanded-load
    restart and the settling test of the residuals guard the judgement then.)"""
    cfg = load_eds_config()
    level, noise = _gas_15_pct(cfg)
    i = cfg.steady_keys.index("brake_power")
    drift = np.zeros_like(level)
    drift[i] = 0.06 * level[i]
    assert _run(cfg, level, noise, drift) < 0.05
    # a boost ramp of 2 %/s (70 mbar over the window, allowance 27 mbar) as well
    j = cfg.steady_keys.index("charge_air_pressure")
    drift = np.zeros_like(level)
    drift[j] = 0.02 * level[j]
    assert _run(cfg, level, noise, drift) < 0.05


# ---------------------------------------------------------------- the scavenge-onset band
from dftwin.eds.low_load import OnsetCovariance, load_onset_covariances, onset_terms  # noqa: E402


class _Model:
    """A stand-in with the shipped model's onset band and stamp."""

    def __init__(self, created):
        from dftwin.ddmodel.default import load_default_model

        real = load_default_model()
        self.heldout = real.heldout
        self.created = created


def test_onset_covariance_belongs_to_the_shipped_model():
    from dftwin.ddmodel.default import load_default_model

    cfg = load_eds_config()
    got = load_onset_covariances(cfg.raw, load_default_model())
    assert set(got) == {1, 2}
    # another model (another stamp): no onset covariance, the per-parameter band stays
    assert load_onset_covariances(cfg.raw, _Model("another build")) == {}


def test_onset_terms_inside_and_outside_the_band():
    oc = OnsetCovariance(["a", "b"], [[0.6, 0.8]], [0.02], [0.001, 0.002], (16.0, 23.0))
    names = ["x", "b", "a"]
    ms = np.array([0.003, 0.01, 0.01])
    out, cov = onset_terms({1: oc}, 1, 20.0, names, ms, 5e-4)
    assert out.tolist() == [0.003, 5e-4, 5e-4]
    assert cov[0].tolist() == [0.0, 0.0, 0.0]
    assert cov[1, 1] == pytest.approx(0.8**2 * 0.02**2 + 0.002**2)
    assert cov[1, 2] == pytest.approx(0.6 * 0.8 * 0.02**2)
    same, none = onset_terms({1: oc}, 1, 24.0, names, ms, 5e-4)
    assert none is None and same is ms
    assert onset_terms({1: oc}, 2, 20.0, names, ms, 5e-4)[1] is None


def test_onset_covariance_passes_the_pattern_and_not_a_single_bias():
    """Along the measured directions a healthy error is cheap; a 2 % bias of one parameter is not."""
    from dftwin.ddmodel.default import load_default_model

    cfg = load_eds_config()
    oc = load_onset_covariances(cfg.raw, load_default_model())[1]
    inv = np.linalg.inv(oc.matrix)
    t = cfg.raw["low_load"]["onset"]["diesel"]
    v = np.asarray(t["directions"])
    amp = np.asarray(t["amplitude_max"])
    healthy = amp[0] * v[0] + amp[1] * v[1]  # the largest error seen along both at once
    assert healthy @ inv @ healthy <= 2.0  # 1 sigma along each (the residual part only lowers it)
    for i, name in enumerate(oc.names):
        e = np.zeros(len(oc.names))
        e[i] = 0.02
        assert e @ inv @ e > 50.0, name  # well past any detection threshold (chi2 at 1e-4: ~15-45)
