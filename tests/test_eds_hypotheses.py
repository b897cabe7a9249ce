"""The competing-hypotheses decision (dftwin.eds.hypotheses) and the shipped signature file."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dftwin.eds.hypotheses import (
    _lower_inverse,
    chi2_quantile,
    decide,
    load_hypothesis_config,
    segment_fit,
)
from dftwin.eds.signatures import load_signature_doc, read_signatures
from dftwin.signals import MONITORED


def _cfg(**over):
    from dftwin.eds.config import load_eds_config

    raw = load_eds_config().raw
    raw = {**raw, "hypotheses": {**raw["hypotheses"], **over}}
    return load_hypothesis_config(raw, "test")


def test_chi2_quantiles_match_tables():
    # textbook values: chi2(1) 0.999 -> 10.83, chi2(2) 0.99 -> 9.21, chi2(10) 0.999 -> 29.59, chi2(20) 1e-4 -> 52.39
    assert chi2_quantile(1e-3, 1) == pytest.approx(10.83, rel=2e-3)
    assert chi2_quantile(1e-2, 2) == pytest.approx(9.21, rel=2e-3)
    assert chi2_quantile(1e-3, 10) == pytest.approx(29.59, rel=1e-2)
    assert chi2_quantile(1e-4, 20) == pytest.approx(52.39, rel=1e-2)


@given(st.floats(-0.2, 0.2), st.integers(0, 10_000))
@settings(max_examples=40, deadline=None)
def test_segment_fit_recovers_a_piecewise_linear_size(theta, seed):
    rng = np.random.default_rng(seed)
    sizes = np.array([-1.0, -0.1, -0.01, 0.0, 0.01, 0.1, 1.0])
    base = rng.normal(size=5)
    bend = rng.normal(size=5)
    pw = np.array([z * base + (abs(z) ** 1.5) * bend for z in sizes])
    # the response at theta on the piecewise-linear curve
    i = int(np.clip(np.searchsorted(sizes, theta) - 1, 0, sizes.size - 2))
    w = (theta - sizes[i]) / (sizes[i + 1] - sizes[i])
    r = (1 - w) * pw[i] + w * pw[i + 1]
    th, j, sg = segment_fit(r, sizes, pw)
    assert j == pytest.approx(0.0, abs=1e-12)
    assert th == pytest.approx(theta, abs=1e-9)
    assert sg > 0


def test_lower_inverse():
    a = np.tril(np.random.default_rng(1).normal(size=(7, 7))) + 4 * np.eye(7)
    assert np.allclose(_lower_inverse(a) @ a, np.eye(7))


def _hyps(n=6):
    sizes = np.array([-1.0, 0.0, 1.0])
    e = np.eye(n)
    out = []
    for k in range(n):
        out.append((f"s{k}", "sensor", (f"s{k}",), sizes, np.array([-e[k], 0 * e[k], e[k]])))
    # a sensor that moves parameters 0 and 1 together (like speed: power and air flow)
    v = e[0] + 0.8 * e[1]
    out.append(("ctrl", "sensor", ("ctrl",), sizes, np.array([-v, 0 * v, v])))
    return out


def test_healthy_noise_not_detected_and_single_fault_isolated():
    cfg = _cfg()
    rng = np.random.default_rng(0)
    n = 6
    chol = np.eye(n) * 0.002
    false = 0
    for _ in range(300):
        dec = decide(rng.normal(size=n) * 0.002, chol, _hyps(n), cfg.priors, cfg)
        false += dec.detected
    assert false <= 2  # alpha 1e-4 per judgement and a Bonferroni GLR: practically never
    r = rng.normal(size=n) * 0.002
    r[3] += 0.02  # sensor 3 reads 2 % high: 10 sigma
    dec = decide(r, chol, _hyps(n), cfg.priors, cfg)
    assert dec.detected and dec.isolated and dec.best.name == "s3"
    assert dec.best.theta[0] == pytest.approx(0.02, abs=0.006)
    assert dec.best.sigma[0] == pytest.approx(0.002, rel=1e-6)


def test_two_explanations_alike_are_not_isolated():
    """Parameters 0 and 1 deviate as the control sensor predicts, but also as s0 + s1 would:
    the single control-sensor fault wins on its prior (one fault is likelier than two)."""
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    r = np.zeros(n)
    r[0], r[1] = 0.02, 0.016
    dec = decide(r, chol, _hyps(n), cfg.priors, cfg)
    assert dec.best.name == "ctrl" and dec.isolated
    # the same deviation on parameter 0 alone: s0 or ctrl with a poor fit; s0 explains it exactly
    r = np.zeros(n)
    r[0] = 0.02
    dec = decide(r, chol, _hyps(n), cfg.priors, cfg)
    assert dec.best.name == "s0"
    # an ambiguous pattern (halfway): no winner by the margin -> not isolated
    r = np.zeros(n)
    r[0], r[1] = 0.02, 0.008
    dec = decide(r, chol, _hyps(n), cfg.priors, cfg)
    assert dec.detected and not dec.isolated


def test_an_unmodelled_pattern_is_inconsistent():
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    r = np.full(n, 0.02) * np.array([1, -1, 1, -1, 1, -1])
    dec = decide(r, chol, _hyps(n), cfg.priors, cfg)
    assert dec.detected and not dec.isolated and not dec.consistent


def test_shipped_signature_file_is_current_and_complete():
    from dftwin.ddmodel.default import data_hash

    doc = read_signatures("sensor")
    assert doc["schema"] == "dftwin-signatures/1"
    assert doc["generated_by"] == "python -m dftwin.eds.build_signatures"
    assert doc["twin_data_hash"] == data_hash(), "twin data changed: run python -m dftwin.eds.build_signatures"
    assert doc["parameters"] == list(MONITORED)
    for mode in ("diesel", "gas", "gas_ewg_imposed"):
        m = doc["modes"][mode]
        assert "engine_speed" in m["hypotheses"] and "charge_air_pressure" in m["hypotheses"]
        for h in m["hypotheses"].values():
            rd = np.asarray(h["rd"])
            assert rd.shape == (len(m["loads"]), len(MONITORED)) and np.all(np.isfinite(rd))
    sets = load_signature_doc(doc, list(MONITORED), "sensor.json")
    assert set(sets) == {"diesel", "gas", "gas_ewg_imposed"}


def test_signatures_have_the_physics_of_the_loops():
    doc = read_signatures("sensor")
    p = {n: i for i, n in enumerate(doc["parameters"])}
    # speed reads 1 % high: the governor slows the engine ~1 %; constant torque: brake power -1 %
    for mode in ("diesel", "gas"):
        rd = np.asarray(doc["modes"][mode]["hypotheses"]["engine_speed"]["rd"])
        assert np.all(np.abs(rd[:, p["brake_power"]] + 0.0099) < 0.001)
    # diesel boost: monitoring only, its own reading moves, nothing else
    rd = np.asarray(doc["modes"]["diesel"]["hypotheses"]["charge_air_pressure"]["rd"])
    assert np.allclose(rd[:, p["charge_air_pressure"]], 0.01, atol=1e-6)
    assert np.abs(np.delete(rd, p["charge_air_pressure"], axis=1)).max() < 1e-6
    # gas boost reads high: the EWG controller opens the EWG and holds the reading near its target
    rd = np.asarray(doc["modes"]["gas"]["hypotheses"]["charge_air_pressure"]["rd"])
    assert np.all(rd[:, p["waste_gate_opening"]] > 0.01)
    assert np.all(np.abs(rd[:, p["charge_air_pressure"]]) < 0.005)
    # with the EWG imposed the boost loop is open: the reading shows the error
    rd = np.asarray(doc["modes"]["gas_ewg_imposed"]["hypotheses"]["charge_air_pressure"]["rd"])
    assert np.allclose(rd[:, p["charge_air_pressure"]], 0.01, atol=1e-4)
    assert not math.isnan(doc["linearity"]["gas:engine_speed"])


def _with_degradation(n=6):
    """The sensors of :func:`_hyps` and one degradation moving parameters 0, 2 and 4 (non-linear)."""
    sizes = np.array([0.0, 0.05, 0.1, 1.0])
    v = np.zeros(n)
    v[0], v[2], v[4] = 0.4, -0.3, 0.2
    curve = np.array([0.0 * v, 0.05 * v, 0.12 * v, 1.5 * v])
    return _hyps(n) + [("comp", "degradation", ("comp",), sizes, curve)], curve[2]


def test_a_sensor_fault_during_a_degradation_is_fitted_beside_it():
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    hyps, deg_at_01 = _with_degradation(n)
    rng = np.random.default_rng(5)
    r = deg_at_01 + rng.normal(size=n) * 0.002
    r[3] += 0.04  # sensor 3 reads 4 % high while the component is degraded by 0.1
    dec = decide(r, chol, hyps, cfg.priors, cfg)
    assert dec.isolated and dec.best.targets == ("s3",) and dec.best.kind == "sensor"
    assert dec.best.theta[0] == pytest.approx(0.04, abs=0.006)
    assert dec.background is not None and dec.background.targets == ("comp",)
    assert dec.background.theta[0] == pytest.approx(0.1, abs=0.01)


@given(st.floats(0.03, 0.5), st.integers(0, 10_000))
@settings(max_examples=30, deadline=None)
def test_a_degradation_alone_never_gets_a_sensor_beside_it(theta, seed):
    """A degradation on its own (within its signature's error) is never split into degradation + a
    sensor fault: a CF on a healthy sensor is worse than none."""
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    hyps, _ = _with_degradation(n)
    rng = np.random.default_rng(seed)
    sizes, curve = hyps[-1][3], hyps[-1][4]
    i = int(np.clip(np.searchsorted(sizes, theta) - 1, 0, sizes.size - 2))
    w = (theta - sizes[i]) / (sizes[i + 1] - sizes[i])
    # the true response off the signature by up to half the signature error on each parameter
    mis = 1.0 + 0.5 * cfg.signature_error * rng.uniform(-1.0, 1.0, size=n)
    r = ((1 - w) * curve[i] + w * curve[i + 1]) * mis + rng.normal(size=n) * 0.002
    dec = decide(r, chol, hyps, cfg.priors, cfg)
    assert dec.background is None
    assert dec.best.kind == "degradation"


@given(st.floats(0.03, 0.5), st.integers(0, 10_000),
       st.sampled_from(sorted((m, c) for m, t in _cfg().signature_error_by.items() for c in t)))
@example(0.5, 663, ("gas", "air_filter"))  # found by hypothesis: the LS size 0.21 (true 0.5) passed the sensor start
@settings(max_examples=50, deadline=None)
def test_no_sensor_beside_a_degradation_within_its_measured_signature_error(theta, seed, mode_component):
    """With a component's measured signature error (eds.toml [hypotheses.signature_error_by]), a
    pure degradation pattern off its signature by up to that error on every parameter never gets
    a sensor fault beside it."""
    mode, component = mode_component
    cfg = _cfg()
    eps = cfg.signature_error_by[mode][component]
    n = 6
    chol = np.eye(n) * 0.002
    hyps, _ = _with_degradation(n)
    hyps[-1] = (component, *hyps[-1][1:])
    rng = np.random.default_rng(seed)
    sizes, curve = hyps[-1][3], hyps[-1][4]
    i = int(np.clip(np.searchsorted(sizes, theta) - 1, 0, sizes.size - 2))
    w = (theta - sizes[i]) / (sizes[i + 1] - sizes[i])
    mis = 1.0 + eps * rng.uniform(-1.0, 1.0, size=n)
    r = ((1 - w) * curve[i] + w * curve[i + 1]) * mis + rng.normal(size=n) * 0.002
    dec = decide(r, chol, hyps, cfg.priors, cfg, mode=mode)
    assert dec.background is None  # never a sensor beside the degradation
    if eps <= 0.25:
        # still recognisably the degradation (a component whose off-grid response differs by up to
        # 72-100 %, gas-mode air filter and compressor, may be any pattern at all)
        assert dec.best.kind == "degradation"


def test_measured_signature_error_lets_a_sensor_fault_on_the_same_reading_be_isolated():
    """A 3 % sensor bias on a reading the degradation moves by +8 % (the diesel boost case): within
    the blanket 15 % signature error the degradation alone passes, with a measured 5 % it does not,
    and the sensor is fitted beside the degradation."""
    n = 6
    chol = np.eye(n) * 0.002
    hyps, _ = _with_degradation(n)
    curve = hyps[-1][4]
    v = curve[2] / 0.12  # the direction of the response (on the curve between breakpoints 0.1 and 1)
    r = 0.08 / v[0] * v  # a degradation moving parameter 0 by +8 %
    r[0] += 0.03
    blanket = _cfg(signature_error=0.15)
    dec = decide(r, chol, hyps, blanket.priors, blanket)
    assert dec.background is None  # the blanket error hides the sensor fault
    measured = _cfg(signature_error_by={"diesel": {"comp": 0.05}})
    dec = decide(r, chol, hyps, measured.priors, measured, mode="gas")
    assert dec.background is None  # the gas figure is not given: the blanket applies
    dec = decide(r, chol, hyps, measured.priors, measured, mode="diesel")
    assert dec.background is not None and dec.background.targets == ("comp",)
    assert dec.best.targets == ("s0",) and dec.best.theta[0] == pytest.approx(0.03, abs=0.005)


def test_health_tracker_trend():
    from dftwin.eds.health import HealthTracker

    h = HealthTracker(interval=5.0)
    for k in range(40):
        t = 10.0 + k * 2.5
        h.observe(t, "turbine", 0.001 * (t - 10.0), 0.001)
    h.alarmed(80.0, "turbine")
    s = h.summary()["turbine"]
    assert s["trend_per_s"] == pytest.approx(0.001, rel=0.05)
    assert s["severity"] == pytest.approx(0.0975) and s["health"] == pytest.approx(1 - 0.0975)
    assert s["alarmed_at"] == 80.0 and s["first_seen"] == 10.0
    assert len(s["history"]) == 20  # one point per 5 s interval


def test_measure_signature_error_rejects_a_bad_floor(capsys):
    from dftwin.eds.measure_signature_error import main

    assert main(["--floor", "2"]) == 2
    assert "--floor" in capsys.readouterr().err


def test_signature_error_by_component_is_read_and_range_checked():
    from dftwin.errors import DataFileError

    cfg = _cfg()
    for mode in ("diesel", "gas"):
        assert set(cfg.signature_error_by[mode]) >= {"compressor", "turbine", "turbine_nozzle", "injectors"}
    with pytest.raises(DataFileError, match="signature_error_by.diesel"):
        _cfg(signature_error_by={"diesel": {"turbine": 1.5}})
