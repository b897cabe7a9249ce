"""The EDS on a drifting sensor: recognised, followed, failed past its limit; never on a healthy one.

Hand-made engine (tests/eds_helpers.FakeEngine): the monitoring sensors' errors act on their own
reading, the correction factors as the loop applies them."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from dftwin.eds import EngineDiagnostics
from eds_helpers import FakeEngine, FakeModel, kinds

SENSORS = ("turbine_outlet_temperature", "turbine_inlet_temperature", "charge_air_temperature", "turbocharger_speed")


def _run_with(eng, eds, t0, t1, extra_of_t, at=None):
    """Run ``eng`` from ``t0`` to ``t1`` with ``eng.extra = extra_of_t(t)`` set every cycle."""
    ev = []
    for k in range(int(round((t1 - t0) / 0.1))):
        t = round(t0 + 0.1 * k, 10)
        if at:
            for when, fn in at.items():
                if abs(t - when) < 0.05:
                    fn(eng)
        eng.extra = extra_of_t(t)
        ev += eng.run(eds, t, t + 0.1)
    return ev


def _no_cf_after_failure(eds, sensor):
    failed = [d["time"] for d in eds.detections if d["signal"] == sensor and d["classification"] == "sensor_failure"]
    if failed:
        assert all(c["time"] <= failed[0] for c in eds.corrections if c["signal"] == sensor)
        assert sensor not in eds.correction_factors


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow], phases=[Phase.explicit, Phase.generate])
@given(rate=st.floats(0.0003, 0.0015), sign=st.sampled_from([-1.0, 1.0]), sensor=st.sampled_from(SENSORS),
       seed=st.integers(0, 50))
def test_a_drift_is_recognised_with_its_rate_followed_or_failed(rate, sign, sensor, seed):
    """Any drift past the band: one drift detection, its rate within 25 % (from the fit since the first CF),
    every factor towards the truth; at the end either failed (past the limit, no factor) or followed
    (corrected reading within 0.5 % of the truth)."""
    r = sign * rate
    eng = FakeEngine(mode=1, noise=0.002, seed=seed)
    eds = EngineDiagnostics(FakeModel())
    eng.run(eds, 0, 10)
    err = lambda t: r * max(0.0, t - 10.0)  # noqa: E731 - relative error of the raw reading
    t_end = 10.0 + min(0.07 / rate, 160.0)
    ev = _run_with(eng, eds, 10, t_end, lambda t: {sensor: err(t)})
    drift = [d for d in eds.detections if d.get("kind") == "drift" and d["classification"] == "sensor_abnormality"]
    assert len(drift) == 1 and drift[0]["signal"] == sensor
    assert drift[0]["drift_rate"] == pytest.approx(r, rel=0.25)
    assert drift[0]["drift_rate_pct_per_s"] == pytest.approx(100.0 * drift[0]["drift_rate"])
    for c in eds.corrections:
        assert c["signal"] == sensor and (c["total"] - 1.0) * r < 0.0
    _no_cf_after_failure(eds, sensor)
    limit = eds._drift_limit(sensor)
    summary = eds.drift_summary()[sensor]
    failed = [d for d in eds.detections if d["classification"] == "sensor_failure"]
    e_end = err(t_end)
    if failed:
        assert [d["kind"] for d in failed] == ["drift"] and summary["state"] == "failed"
        # declared at the limit, not long before or after (the line lags the reading by its window)
        assert abs(failed[0]["accumulated_error"]) == pytest.approx(limit, abs=0.003)
        assert abs(err(failed[0]["time"])) >= limit - 0.004
        assert kinds(ev, "sensor_failure")[0]["failure"] == "drift"
    else:
        assert abs(e_end) < limit + 0.004
        total = eds.correction_factors[sensor]
        assert abs((1.0 + e_end) * total - 1.0) < 0.005


def test_a_drift_that_stops_gets_a_constant_factor_again():
    """Drifting to +2.5 %, then holding: the line over-runs it, an estimate falls short of it: tracking ends,
    the corrected reading ends within 1 % of the truth and the sensor is not failed."""
    s = "turbine_outlet_temperature"
    eng = FakeEngine(mode=1, noise=0.002, seed=3)
    eds = EngineDiagnostics(FakeModel())
    eng.run(eds, 0, 10)
    err = lambda t: min(0.001 * max(0.0, t - 10.0), 0.025)  # noqa: E731
    ev = _run_with(eng, eds, 10, 160, lambda t: {s: err(t)})
    assert kinds(ev, "drift_stopped") or kinds(ev, "drift_held")
    assert not [d for d in eds.detections if d["classification"] == "sensor_failure"]
    assert abs((1.0 + err(160)) * eds.correction_factors[s] - 1.0) < 0.01


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_bias_after_its_cf_is_not_re_corrected_on_the_references_transient_error(sign):
    """Adversarial: a genuine 4 % bias corrected, then load changes. Right after each change the corrected
    reading is off the way the bias was (the reference's transient error, decaying with 8 s); it is not a drift:
    no drift verdict, no second factor, the sensor never failed."""
    s = "turbine_outlet_temperature"
    eng = FakeEngine(mode=1, noise=0.002, seed=11)
    eds = EngineDiagnostics(FakeModel())
    eng.run(eds, 0, 10)
    _run_with(eng, eds, 10, 40, lambda t: {s: sign * 0.04})
    assert len(eds.corrections) == 1
    changes = (60.0, 110.0, 160.0)
    loads = {60.0: 75.0, 110.0: 50.0, 160.0: 90.0}

    def extra(t):
        last = max((c for c in changes if c <= t), default=None)
        bump = 0.0 if last is None else sign * 0.025 * math.exp(-(t - last - 2.0) / 8.0) * (t >= last + 2.0)
        return {s: (1.0 + sign * 0.04) * (1.0 + bump) - 1.0}

    at = {c: (lambda e, L=loads[c]: setattr(e, "load", L)) for c in changes}
    ev = _run_with(eng, eds, 40, 220, extra, at=at)
    assert not [d for d in eds.detections if d.get("kind") == "drift"]
    assert not [d for d in eds.detections if d["classification"] == "sensor_failure"]
    assert len(eds.corrections) == 1 and s in eds.correction_factors
    assert eds.correction_factors[s] == pytest.approx(1.0 / (1.0 + sign * 0.04), rel=3e-3)
    assert not kinds(ev, "correction_withdrawn")


def test_an_offset_after_a_load_change_is_updated_but_not_called_a_drift():
    """A bias whose relative size changes with the load (an offset): the corrected reading is off again at
    the new load and holds still there; the factor may be updated, but only growth at one level is a drift."""
    s = "charge_air_temperature"
    eng = FakeEngine(mode=1, noise=0.002, seed=12)
    eds = EngineDiagnostics(FakeModel())
    eng.run(eds, 0, 10)
    size = {100.0: 0.03, 60.0: 0.05}
    _run_with(eng, eds, 10, 50, lambda t: {s: size[eng.load]}, at={})
    _run_with(eng, eds, 50, 140, lambda t: {s: size[eng.load]}, at={60.0: lambda e: setattr(e, "load", 60.0)})
    assert not [d for d in eds.detections if d.get("kind") == "drift"]
    assert not [d for d in eds.detections if d["classification"] == "sensor_failure"]
    assert abs((1.0 + 0.05) * eds.correction_factors[s] - 1.0) < 0.01


def test_healthy_engine_with_load_changes_gets_nothing():
    eng = FakeEngine(mode=1, noise=0.002, seed=13)
    eds = EngineDiagnostics(FakeModel())
    eng.run(eds, 0, 150, at={40.0: lambda e: setattr(e, "load", 60.0), 90.0: lambda e: setattr(e, "load", 85.0)})
    assert eds.corrections == [] and eds.detections == [] and eds.drift_summary() == {}
