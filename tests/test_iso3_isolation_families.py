"""Isolation in the degradation_sensor, load_step and triple families (issue #8).

Two decision-rule changes of ``dftwin.eds.hypotheses.decide``, each tested on the situation of its
family and adversarially (docs/eds.md "A sensor fault beside a degradation", "Signature error of
the sensor hypotheses"):

* a degradation *validated* here (alone within the noise, without signature error) keeps its
  signature error only on the change of its prediction: a sensor fault appearing later beside a
  large degradation is no longer absorbed by ``eps x |s(theta)|``;
* the control-sensor hypotheses carry their measured per-parameter signature error off the grid
  (``[hypotheses.sensor_signature_error]``), so a speed or boost bias at a hot corner or between
  grid loads stays consistent.
"""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dftwin.eds.hypotheses import (
    _response,
    chi2_quantile,
    decide,
    load_hypothesis_config,
    signature_sigma,
    signature_validated,
    validated_bound,
)


def _cfg(hyp_over=None):
    from dftwin.eds.config import load_eds_config

    raw = load_eds_config().raw
    raw = {**raw, "hypotheses": {**raw["hypotheses"], **(hyp_over or {})}}
    return load_hypothesis_config(raw, "test")


def _hyps(n=6):
    """Sensors s0..s{n-1} (one parameter each), a control sensor moving 0 and 1, and a degradation."""
    sizes = np.array([-1.0, 0.0, 1.0])
    e = np.eye(n)
    out = [(f"s{k}", "sensor", (f"s{k}",), sizes, np.array([-e[k], 0 * e[k], e[k]])) for k in range(n)]
    v = e[0] + 0.8 * e[1]
    out.append(("ctrl", "sensor", ("ctrl",), sizes, np.array([-v, 0 * v, v])))
    dv = np.zeros(n)
    dv[0], dv[2], dv[4] = 0.4, -0.3, 0.2
    dsizes = np.array([0.0, 0.1, 0.2, 1.0])
    out.append(("comp", "degradation", ("comp",), dsizes, np.array([0.0 * dv, 0.05 * dv, 0.12 * dv, 1.5 * dv])))
    return out


def _deg(hyps, theta):
    h = hyps[-1]
    return _response(h[3], h[4], theta)


# ---------------------------------------------------------------- a sensor beside a validated degradation
def test_a_sensor_fault_beside_a_large_validated_degradation_is_isolated():
    """The exhaust-valve case: a large degradation fits the settled residuals within the noise; then a
    sensor reading goes 8 % high. With the blanket signature error the degradation alone still passes
    (the fault hides in eps x its large prediction); validated, the sensor is fitted beside it."""
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    hyps = _hyps(n)
    rng = np.random.default_rng(3)
    theta = 0.6
    before = _deg(hyps, theta) + rng.normal(size=n) * 0.002
    dec0 = decide(before, chol, hyps, cfg.priors, cfg)
    v = signature_validated(dec0, cfg)
    assert v is not None and v[0] == "comp" and v[1][0] == pytest.approx(theta, rel=0.02)
    after = _deg(hyps, theta) + rng.normal(size=n) * 0.002
    after[2] += 0.08  # sensor 2 reads 8 % high (the degradation moves that parameter by -18 %)
    blind = decide(after, chol, hyps, cfg.priors, cfg)
    assert blind.background is None and blind.best.kind == "degradation"  # the old rule: absorbed
    dec = decide(after, chol, hyps, cfg.priors, cfg, validated=dict([v]))
    assert dec.isolated and dec.best.targets == ("s2",)
    assert dec.best.theta[0] == pytest.approx(0.08, abs=0.006)  # the shared parameter: ~2 sigma
    assert dec.background is not None and dec.background.targets == ("comp",)


def test_validation_is_void_outside_its_severity_band():
    """A degradation that moved on (a ramp past validated_tolerance) gets its full signature error back."""
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    hyps = _hyps(n)
    r = _deg(hyps, 0.6)
    r[2] += 0.06
    far = decide(r, chol, hyps, cfg.priors, cfg, validated={"comp": (0.6 / (1.0 + 2.0 * cfg.validated_tolerance), 5.0)})
    assert far.background is None and far.best.kind == "degradation"
    off = _cfg({"validated_tolerance": 0.0})
    dec = decide(r, chol, hyps, off.priors, off, validated={"comp": (0.6, 5.0)})
    assert dec.background is None  # tolerance 0: the rule is off


@given(st.floats(0.05, 0.9), st.floats(-1.0, 1.0), st.integers(0, 10_000))
@settings(max_examples=60, deadline=None)
def test_a_validated_degradation_alone_never_gets_a_sensor_beside_it(theta, drift, seed):
    """Adversarial: the engine degrades and nothing else happens. The true response is off the
    signature by up to the blanket error on every parameter (a fixed mismatch at this operating
    point); whatever was validated on an earlier window, a later window at a severity within the
    tolerance band (the mismatch scaling with it) never puts a sensor beside the degradation."""
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    hyps = _hyps(n)
    rng = np.random.default_rng(seed)
    mis = 1.0 + cfg.signature_error * rng.uniform(-1.0, 1.0, size=n)
    before = _deg(hyps, theta) * mis + rng.normal(size=n) * 0.002
    v = signature_validated(decide(before, chol, hyps, cfg.priors, cfg), cfg)
    now = theta * (1.0 + drift * cfg.validated_tolerance)
    after = _deg(hyps, now) * mis + rng.normal(size=n) * 0.002
    dec = decide(after, chol, hyps, cfg.priors, cfg, validated=dict([v]) if v else None)
    assert dec.background is None
    assert not (dec.isolated and dec.best.kind in ("sensor", "sensors"))


def test_signature_validated_needs_a_degradation_alone_isolated():
    cfg = _cfg()
    n = 6
    chol = np.eye(n) * 0.002
    hyps = _hyps(n)
    r = _deg(hyps, 0.5) * (1.0 + np.array([0.05, 0.0, -0.05, 0.0, 0.05, 0.0]))  # off its shape, within eps
    dec = decide(r, chol, hyps, cfg.priors, cfg)
    v = signature_validated(dec, cfg)
    assert v is not None and v[1][1] == pytest.approx(dec.best.cost)  # the mismatch measured by J
    assert v[1][1] > chi2_quantile(cfg.alpha_consistent, n - 1)
    r = np.zeros(n)
    r[3] = 0.03
    assert signature_validated(decide(r, chol, hyps, cfg.priors, cfg), cfg) is None  # a sensor winner
    # a later window whose cost jumped beyond the bound (a sensor fault hiding in the allowance) is
    # not taken as the new validation
    jump = _deg(hyps, 0.5) * (1.0 + np.array([0.05, 0.0, -0.05, 0.0, 0.05, 0.0]))
    jump[2] += 0.08
    dec2 = decide(jump, chol, hyps, cfg.priors, cfg)
    if dec2.best.kind == "degradation" and dec2.background is None and dec2.isolated:
        assert dec2.best.cost > validated_bound(v[1][1], n, cfg)
        assert signature_validated(dec2, cfg, previous=v) is None


# ---------------------------------------------------------------- measured sensor signature error
def test_sensor_signature_error_floor_per_parameter():
    cfg = _cfg()
    pred = np.array([0.02, -0.03, 0.0, -0.004])
    params = ("charge_air_pressure", "charge_air_mass_flow", "nox", "turbocharger_speed")
    blanket = signature_sigma(cfg, "engine_speed", "sensor", pred, "diesel")
    assert np.allclose(blanket, cfg.signature_error * np.abs(pred))  # no names: the blanket figure
    got = signature_sigma(cfg, "engine_speed", "sensor", pred, "diesel", params)
    per = cfg.sensor_signature_error["diesel"]["engine_speed"]
    assert got[2] == pytest.approx(per["nox"] * 0.03)  # predicted 0, moved by a share of the largest
    assert np.all(got >= blanket - 1e-15)
    # the EWG-imposed set (boost loop open) and the degradations keep their own figures
    assert np.allclose(signature_sigma(cfg, "engine_speed", "sensor", pred, "gas_ewg_imposed", params),
                       cfg.signature_error * np.abs(pred))
    assert np.allclose(signature_sigma(cfg, "engine_speed", "degradation", pred, "diesel", params),
                       cfg.signature_error * np.abs(pred))


def test_sensor_signature_error_is_range_checked():
    from dftwin.errors import DataFileError

    with pytest.raises(DataFileError, match="sensor_signature_error.diesel.engine_speed"):
        _cfg({"sensor_signature_error": {"diesel": {"engine_speed": {"nox": 2.0}}}})
    with pytest.raises(DataFileError, match="validated_tolerance"):
        _cfg({"validated_tolerance": -0.1})


def _shipped(mode, load, cond=None):
    """Sensor and degradation hypotheses of the shipped signatures on the active axis, and its names."""
    from dftwin.eds.build_signatures import _INACTIVE
    from dftwin.eds.signatures import load_shipped
    from dftwin.signals import MONITORED

    axis = list(MONITORED)
    sets, _ = load_shipped(axis)
    act = [i for i, p in enumerate(axis) if p not in _INACTIVE[mode]]
    hyps = []
    for s in sets[mode]:
        for h, (sizes, rd) in zip(s.hypotheses, s.at(load, cond)):
            hyps.append((h.name, h.kind, (h.target,), sizes, rd[:, act]))
    return hyps, tuple(axis[i] for i in act)


def _chol(cfg, mode, params):
    sig = np.array([max(cfg.model_sigma.get(mode, {}).get(p, 0.0), cfg.model_sigma_floor, 1e-3) for p in params])
    return np.diag(sig)


@given(st.sampled_from(["compressor", "turbine", "turbine_nozzle", "charge_air_cooler", "exhaust_valves"]),
       st.floats(0.5, 3.0), st.floats(27.0, 95.0), st.integers(0, 10_000))
@settings(max_examples=40, deadline=None)
def test_no_sensor_correction_for_a_degradation_with_the_sensor_figures(component, frac, load, seed):
    """Adversarial, on the shipped signatures (diesel): a degradation pattern off its signature by up to
    its measured error is never isolated as a sensor fault with the per-parameter sensor figures."""
    from dftwin.faults.degradation import component_info

    cfg = _cfg()
    hyps, params = _shipped("diesel", load)
    chol = _chol(cfg, "diesel", params)
    rng = np.random.default_rng(seed)
    k = [h[0] for h in hyps].index(component)
    theta = frac * float(component_info(component)["reference_severity"])
    eps = cfg.signature_error_by.get("diesel", {}).get(component, cfg.signature_error)
    r = _response(hyps[k][3], hyps[k][4], theta) * (1.0 + eps * rng.uniform(-1.0, 1.0, size=len(params)))
    r = r + rng.normal(size=len(params)) * np.diag(chol) / 3.0
    dec = decide(r, chol, hyps, cfg.priors, cfg, mode="diesel", params=params)
    assert not (dec.isolated and dec.best.kind in ("sensor", "sensors") and dec.background is None)


def test_a_speed_bias_off_the_grid_is_consistent_with_the_measured_figures():
    """The load_step case: a diesel speed sensor +2.2 % at 64 % load and 318 K ambient, where NOx
    answers twice as strongly as the signature at nominal conditions says (measured by
    measure_sensor_signature_error): consistent with the figures, isolated at its size."""
    cfg = _cfg()
    hyps, params = _shipped("diesel", 64.0)
    chol = np.eye(len(params)) * 0.0006  # the window's 1-sigma there (0.05-0.12 %)
    k = [h[0] for h in hyps].index("engine_speed")
    r = _response(hyps[k][3], hyps[k][4], 0.022)
    i = params.index("nox")
    big = float(np.max(np.abs(r)))
    r[i] += -0.95 * cfg.sensor_signature_error["diesel"]["engine_speed"]["nox"] * big  # within the figure
    dec = decide(r, chol, hyps, cfg.priors, cfg, mode="diesel", params=params)
    assert dec.isolated and dec.best.targets == ("engine_speed",)
    assert dec.best.theta[0] == pytest.approx(0.022, abs=0.003)


# ---------------------------------------------------------------- end to end, constructed on other draws
def _run(scenario):
    from dftwin.campaign.run import _engine_ref, _model
    from dftwin.scenario import scenario_from_dict
    from dftwin.uds.simulation import UnifiedDigitalSystem

    eng = _engine_ref(None)
    uds = UnifiedDigitalSystem(scenario_from_dict(scenario), model=_model(eng), engine=eng)
    return uds.run(None, show_progress=False)


def _noise_faults():
    from dftwin.eds.config import load_eds_config

    noise = load_eds_config().raw["residuals"]["noise"]
    return [{"signal": s, "kind": "noise", "value": float(v), "start": 0.0, "end": None}
            for s, v in noise.items() if s != "gas_manifold_pressure"]


def _scenario(name, load, amb, cool, degradation, sensor_fault, seed, duration=200.0):
    return {"name": name, "duration": duration, "seed": seed,
            "operating_point": {"mode": "diesel", "load": load, "ambient_temperature": amb,
                                "air_cooler_coolant_temperature": cool},
            "uds": {"enabled": True}, "faults": _noise_faults() + ([sensor_fault] if sensor_fault else []),
            "load_steps": [], "degradations": [degradation]}


@pytest.mark.slow
@pytest.mark.parametrize("with_sensor", [True, False])
def test_boost_bias_after_an_exhaust_valve_degradation_end_to_end(with_sensor):
    """Drawn afresh (not a campaign id): 2 cylinders' exhaust valves 40 % worn at 78 % diesel load,
    ramped over 50 s; the boost transmitter +4 % from 140 s. The sensor is isolated beside the
    mechanical verdict (no CF beside a degradation); without it, no sensor is ever blamed."""
    fault = {"signal": "charge_air_pressure", "kind": "gain", "value": 1.04, "start": 140.0, "end": None}
    deg = {"component": "exhaust_valves", "severity": 0.40, "start": 20.0, "ramp": 50.0, "cylinders": 2,
           "time_factor": 1.0}
    res = _run(_scenario("iso3-ev-boost", 78.0, 304.0, 300.0, deg, fault if with_sensor else None, 811))
    dets = res.summary["detections"]
    sensors = [d["signal"] for d in dets if d["classification"] in ("sensor_abnormality", "sensor_failure")]
    assert any(d["classification"] == "mechanical_failure" for d in dets)
    assert not res.summary["corrections"]  # never a CF beside a degradation
    if with_sensor:
        assert sensors and sensors[0] == "charge_air_pressure" and set(sensors) == {"charge_air_pressure"}
    else:
        assert not sensors
