"""The gas manifold pressure transmitter: validated against the GVU valve, a failed one trips gas at once.

A frozen, wire-broken, out-of-range or grossly wrong reading leaves the GVU without pressure control (its PI
loop winds the valve away and starves or over-fuels the engine): the ESS must request the safe state (gas
trip, transfer to diesel) within a few seconds, in the closed loop, with or without the EDS.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dftwin.engine.gas import ellipse_flow
from dftwin.engine.xp import SCALAR
from dftwin.faults.spec import FaultSpec
from dftwin.operating_point import OperatingPoint
from dftwin.safety.ess import GasSafety
from dftwin.safety.gas_pressure_validation import GasManifoldPressureValidation, manifold_pressure_from_gvu_valve
from dftwin.safety.limits import load_ess_config
from dftwin.scenario import Scenario
from dftwin.uds.simulation import run_scenario

DT = 0.02
CFG = load_ess_config().gas_pressure_validation


@settings(max_examples=60, deadline=None)
@given(pos=st.floats(2.0, 100.0), p_s=st.floats(4.0, 8.0), ratio=st.floats(0.05, 0.98))
def test_valve_estimate_inverts_the_ellipse_law(pos, p_s, ratio):
    p_m = ratio * p_s
    m = ellipse_flow(2.8 * pos / 100.0, p_s, 300.0, p_m, SCALAR)
    assert manifold_pressure_from_gvu_valve(pos, p_s, m, 2.8, 300.0) == pytest.approx(p_m, rel=1e-6, abs=1e-9)


def test_valve_estimate_nan_when_impossible():
    assert math.isnan(manifold_pressure_from_gvu_valve(10.0, 6.0, 10.0, 2.8, 300.0))  # more flow than the opening passes
    assert math.isnan(manifold_pressure_from_gvu_valve(0.0, 6.0, 0.1, 2.8, 300.0))
    assert math.isnan(manifold_pressure_from_gvu_valve(math.nan, 6.0, 0.1, 2.8, 300.0))


def _drive(reading, estimate, position=30.0, t_end=20.0):
    """Feed the validation ``reading(t)``, ``estimate(t)``; time of the failure (None) and its kind."""
    v = GasManifoldPressureValidation(CFG, (0.0, 10.0), DT)
    for k in range(int(t_end / DT)):
        t = k * DT
        pos = position(t) if callable(position) else position
        if v.update(t, reading(t), estimate(t), pos):
            return t, v.failed
    return None, None


def test_healthy_noisy_reading_passes():
    rng = np.random.default_rng(1)
    # a load ramp: reading and estimate move together, each with its noise
    true = lambda t: 3.0 + 0.02 * t  # noqa: E731
    t, _ = _drive(lambda t: true(t) + 0.0045 * rng.standard_normal(), lambda t: true(t) * (1 + 0.01 * rng.standard_normal()),
                  t_end=40.0)
    assert t is None


def test_frozen_reading_noise_gone_is_found_in_one_second():
    rng = np.random.default_rng(2)
    x = lambda t: 3.5 + (0.0045 * rng.standard_normal() if t < 10.0 else 0.0)  # noqa: E731
    t, kind = _drive(x, lambda t: 3.5)
    assert kind == "frozen" and 10.0 < t <= 11.2


def test_frozen_reading_with_noise_on_top_is_found_as_the_valve_winds_away():
    rng = np.random.default_rng(3)
    true = lambda t: 3.5 if t < 10.0 else 3.5 - 0.06 * (t - 10.0)  # noqa: E731  (twin, 65 % load)
    t, kind = _drive(lambda t: (true(t) if t < 10.0 else 3.5) + 0.0045 * rng.standard_normal(), true)
    assert kind == "frozen" and 10.0 < t <= 15.0


def test_reading_that_stays_while_the_valve_is_shut_is_found():
    x = lambda t: 2.2 + 0.001 * math.sin(40 * t)  # noqa: E731
    t, kind = _drive(x, lambda t: math.nan, position=lambda t: 30.0 if t < 10.0 else 0.2)
    assert kind == "frozen" and 10.0 < t <= 11.5


def test_gain_fault_within_correction_range_is_left_to_the_eds():
    rng = np.random.default_rng(4)
    true = lambda t: 3.0 + 0.01 * t  # noqa: E731
    t, _ = _drive(lambda t: true(t) * (1.1 if t > 10.0 else 1.0) + 0.0045 * rng.standard_normal(), true, t_end=40.0)
    assert t is None


def test_bias_the_gvu_loop_pulls_back_is_live_not_frozen():
    """A +8 % gain at 10 s: the reading steps up, the fast PI pulls it back to the setpoint within ~0.6 s.

    The true pressure (and the valve estimate) fall by the bias while the reading's 1 s means end where they
    began: what the twin shows (campaign seed 2028 C2028-0072, gain +9.85 %, gas 65 %: a gas trip before).
    The reading moved, so it is live: left to the EDS.
    """
    rng = np.random.default_rng(6)
    sp, b = 3.5, 1.08
    true = lambda t: sp if t < 10.0 else sp / b + (sp - sp / b) * math.exp(-(t - 10.0) / 0.25)  # noqa: E731
    t, _ = _drive(lambda t: true(t) * (b if t >= 10.0 else 1.0) + 0.0045 * rng.standard_normal(), true, t_end=30.0)
    assert t is None


def test_large_gain_is_a_discrepancy():
    true = lambda t: 3.0  # noqa: E731
    t, kind = _drive(lambda t: true(t) * (0.6 if t > 10.0 else 1.0), true)
    assert kind in ("discrepancy", "frozen") and 10.0 < t <= 17.0


@pytest.mark.parametrize("factor", [0.6, 1.4])
def test_gross_jump_is_a_discrepancy_at_once(factor):
    """The manifold pressure cannot jump 40 % in one 20 ms step: the transmitter did, so no 6 s wait."""
    t, kind = _drive(lambda t: 3.0 * (factor if t >= 10.0 else 1.0), lambda t: 3.0)
    assert kind == "discrepancy" and t == pytest.approx(10.0, abs=1.5 * DT)


def test_a_fast_true_move_is_not_a_jump():
    """A fast true change the filtered estimate lags (a valve held open, 1.5 bar/s) is not judged at once."""
    rng = np.random.default_rng(7)
    true = lambda t: 3.0 + min(max(t - 10.0, 0.0) * 1.5, 1.5)  # noqa: E731
    t, _ = _drive(lambda t: true(t) + 0.0045 * rng.standard_normal(), true, t_end=30.0)
    assert t is None


def test_eds_reported_failure_trips_gas():
    ess = GasSafety()
    m = {"gas_manifold_pressure": 3.5, "charge_air_pressure": 2.5, "lambda": 2.0, "gvu_valve_position": 30.0}
    sp = {"gas_manifold_pressure_setpoint": 3.5}
    assert ess.update(0.0, m, mode="gas", setpoints=sp) == []
    assert not ess.report_sensor_failure(0.4, "gas_manifold_pressure", "noise", "EDS")  # still carries the pressure
    assert ess.report_sensor_failure(0.5, "gas_manifold_pressure", "frozen", "EDS")
    assert not ess.report_sensor_failure(0.6, "engine_speed", "frozen", "EDS")
    evs = []
    t = 0.5
    while not evs and t < 5.0:
        evs = ess.update(t, m, mode="gas", setpoints=sp)
        t += DT
    delay = ess.config.sensor_declared_delay
    assert delay is not None and ess.config.source.get("sensor_failure.declared_delay")
    assert evs and evs[-1]["condition"] == "sensor_failure" and evs[-1]["time"] == pytest.approx(0.5 + delay, abs=0.03)


# ------------------------------------------------------------------ closed loop
NOISE = (("gas_manifold_pressure", 0.0045), ("charge_air_pressure", 0.012), ("engine_speed", 0.1),
         ("turbine_inlet_temperature", 2.3), ("turbine_outlet_temperature", 1.9))


def _loop(load, faults, duration=30.0, noise_first=True):
    noise = [FaultSpec(s, "noise", v, 0.0) for s, v in NOISE]
    fs = (noise + list(faults)) if noise_first else (list(faults) + noise)
    sc = Scenario(name="t", duration=duration, operating_point=OperatingPoint("gas", load), uds_enabled=False,
                  faults=tuple(fs), seed=5)
    return run_scenario(sc, None, show_progress=False)


def _first(res, kind):
    return next((e for e in res.events if e.get("kind") == kind), None)


def _tit_max(res):
    cols = list(res.columns)
    data = np.asarray(res.data)
    return float(np.nanmax(data[:, cols.index("turbine_inlet_temperature") + data.shape[1] - len(cols)]))


@pytest.mark.slow
@pytest.mark.parametrize("load", [25.0, 65.0, 100.0])
@pytest.mark.parametrize("noise_on_top", [False, True], ids=["noise_gone", "noise_on_top"])
def test_frozen_gas_pressure_trips_gas_in_the_loop(load, noise_on_top):
    res = _loop(load, [FaultSpec("gas_manifold_pressure", "stuck", None, 12.0)], noise_first=not noise_on_top)
    fail = _first(res, "sensor_failure")
    trip = _first(res, "gas_trip")
    assert fail is not None and fail["signal"] == "gas_manifold_pressure" and fail["source"] == "ESS"
    assert trip is not None and trip["condition"] == "sensor_failure"
    # noise gone: 1 s; noise on top: as fast as the GVU winds the valve away from the frozen value (measured on the
    # twin 2.4-3.5 s, up to 9 s when the value froze close to the true pressure and the valve moves slowly)
    assert 12.0 < trip["time"] <= 12.0 + (1.5 if not noise_on_top else 10.0)
    assert res.summary.get("mode_changes")
    assert _tit_max(res) < 1000.0  # no over-fuelling (reference campaign before: 1689 K)
    dets = [d for d in res.summary["detections"] if d["signal"] == "gas_manifold_pressure"]
    assert dets and dets[0]["classification"] == "sensor_failure"


@pytest.mark.slow
@pytest.mark.parametrize("load", [25.0, 100.0])
def test_healthy_gas_run_keeps_its_transmitter(load):
    res = _loop(load, [])
    assert _first(res, "sensor_failure") is None and _first(res, "gas_trip") is None


@pytest.mark.slow
@pytest.mark.parametrize(("load", "fault"), [(30.0, ("gain", 1.04)), (65.0, ("gain", 1.0985)),
                                             (100.0, ("offset", 0.2))], ids=["gain4_30", "gain10_65", "offset_100"])
def test_biased_gas_pressure_keeps_gas_in_the_loop(load, fault):
    """A bias above the setpoint within the correction range is a sensor abnormality for the EDS, not a trip."""
    res = _loop(load, [FaultSpec("gas_manifold_pressure", fault[0], fault[1], 12.0)])
    assert _first(res, "sensor_failure") is None and _first(res, "gas_trip") is None


@pytest.mark.slow
@pytest.mark.parametrize(("load", "fault"), [(80.0, ("gain", 1.4)), (40.0, ("offset", 1.0)), (60.0, ("gain", 0.6))],
                         ids=["gain140_80", "offset+1bar_40", "gain60_60"])
def test_gross_gas_pressure_bias_trips_at_once(load, fault):
    """A bias beyond any correction factor trips gas in the step it appears, before the valve starves the engine.

    Before: a gain of 1.4 at 80 % shut the valve, the engine starved and the late transfer peaked at 1 106 K; a
    +1 bar offset at 40 % was tripped on lambda 5 s later.
    """
    res = _loop(load, [FaultSpec("gas_manifold_pressure", fault[0], fault[1], 12.0)])
    fail, trip = _first(res, "sensor_failure"), _first(res, "gas_trip")
    assert fail is not None and fail["signal"] == "gas_manifold_pressure" and fail.get("failure") == "discrepancy"
    assert trip is not None and trip["time"] <= 12.0 + 3 * DT
    assert _tit_max(res) < 900.0
