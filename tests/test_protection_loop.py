"""Closed-loop protection: control-sensor failures get a substitute, the engine stays safe, transients stay physical.

All runs with the UDS disabled: the ECS's own validation must work without the EDS, as on a real engine.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dftwin.control.protection_config import load_protection_config
from dftwin.faults.spec import FaultSpec, LoadStep
from dftwin.operating_point import OperatingPoint
from dftwin.scenario import Scenario
from dftwin.uds.simulation import run_scenario

TRIP = load_protection_config()["overspeed_trip"]["limit"]


def _run(mode, load, faults=(), duration=40.0, steps=(), **op):
    sc = Scenario(name="t", duration=duration, operating_point=OperatingPoint(mode, load, **op), uds_enabled=False,
                  faults=tuple(faults), load_steps=tuple(steps))
    return run_scenario(sc, None, show_progress=False)


def _loop_failures(res, signal):
    return [d for d in res.summary["detections"]
            if d["signal"] == signal and d["classification"] == "sensor_failure" and d.get("source") == "ECS"]


# --------------------------------------------------------------------- failed speed sensor
SPEED_FAILURES = {
    "wire_break": FaultSpec("engine_speed", "out_of_range", None, 10.0),
    "gain_0.5": FaultSpec("engine_speed", "gain", 0.5, 10.0),
    "offset_-514": FaultSpec("engine_speed", "offset", -514.0, 10.0),
    "frozen": FaultSpec("engine_speed", "stuck", None, 10.0),
}


@pytest.mark.parametrize("mode", ["diesel", "gas"])
@pytest.mark.parametrize("name", list(SPEED_FAILURES))
def test_failed_speed_sensor_during_load_drop_never_overspeeds(name, mode):
    """Fault at 10 s, load drop 80 -> 40 % at 12 s: the true speed stays below the trip, the failure is reported
    once the shaft speed moved 0.5 % (a noise-free frozen reading is indistinguishable until the engine moves)."""
    res = _run(mode, 80.0, [SPEED_FAILURES[name]], duration=40.0, steps=[LoadStep(12.0, 40.0)])
    n = res.to_pandas()["engine_speed"]
    assert n.max() < TRIP, f"true speed reached {n.max():.0f} rpm"
    assert abs(n.iloc[-50:].mean() / 514.0 - 1.0) < 0.01, "the governor does not hold the speed on the substitute"
    fails = _loop_failures(res, "engine_speed")
    assert fails and 10.0 <= fails[0]["time"] < 25.0  # gas unloading ramp 0.5 %/s: the shaft moves 0.5 % by ~21 s
    assert res.summary["control_sensor_status"]["engine_speed"] == "failed"
    # the ECS receives the substitute: the corrected speed is the true speed, not the failed reading
    df = res.to_pandas()
    late = df.index > 30.0
    assert np.allclose(df["engine_speed_corrected"][late], df["engine_speed"][late], rtol=2e-3)
    assert res.summary["shutdown_time"] is None


@pytest.mark.parametrize("gain", [1.05, 0.95])
def test_small_speed_bias_is_left_to_the_eds(gain):
    """Paper U-1/U-2 size (5 % gain): not a control-sensor failure (the EDS corrects it)."""
    res = _run("diesel", 100.0, [FaultSpec("engine_speed", "gain", gain, 5.0)], duration=30.0)
    assert not _loop_failures(res, "engine_speed")


@pytest.mark.parametrize("delay", [0.5, 2.0])
def test_speed_delay_detected_before_the_governor_hunts_away(delay):
    res = _run("gas", 75.0, [FaultSpec("engine_speed", "delay", delay, 10.0),
                             FaultSpec("engine_speed", "noise", 0.1, 0.0)], duration=60.0)
    fails = _loop_failures(res, "engine_speed")
    assert fails and fails[0]["kind"] in ("hunting", "lag")
    n = res.to_pandas()["engine_speed"]
    assert abs(n.max() / 514.0 - 1.0) < 0.05
    assert abs(n.iloc[-100:].mean() / 514.0 - 1.0) < 0.005


def test_independent_overspeed_trip_acts_on_the_backup_pickup():
    """Fuel rack held wide open at low load: the trip on the backup pickup cuts the fuel at 115 %."""
    res = _run("diesel", 30.0, [FaultSpec("fuel_rack", "hold", 100.0, 5.0)], duration=20.0)
    n = res.to_pandas()["engine_speed"]
    assert res.summary["shutdown_time"] is not None
    assert n.max() < TRIP + 10.0  # the engine coasts a little above the trip speed after the fuel cut
    assert any(a["signal"] == "engine_speed" for a in res.summary["alarms"])


# --------------------------------------------------------------------- failed boost sensor
@pytest.mark.parametrize("mode", ["diesel", "gas"])
@pytest.mark.parametrize("kind", ["out_of_range", "stuck"])
def test_failed_boost_sensor_keeps_the_engine_running(mode, kind):
    res = _run(mode, 70.0, [FaultSpec("charge_air_pressure", "noise", 0.012, 0.0),
                            FaultSpec("charge_air_pressure", kind, None, 10.0)],
               duration=60.0, steps=[LoadStep(20.0, 85.0)])
    fails = _loop_failures(res, "charge_air_pressure")
    assert fails and fails[0]["time"] - 10.0 < 3.0
    df = res.to_pandas()
    assert abs(df["engine_speed"].iloc[-50:].mean() / 514.0 - 1.0) < 0.01
    assert df["brake_power"].iloc[-1] == pytest.approx(0.85 * 8775.0, rel=0.02)
    assert df["turbine_inlet_temperature"].max() < 873.0
    # the ECS receives the substitute (boost from the turbocharger speed): within a few % of the true boost
    late = df.index > 15.0
    err = (df["charge_air_pressure_corrected"][late] / df["charge_air_pressure"][late] - 1.0).abs()
    assert err.max() < 0.05


# --------------------------------------------------------------------- physical transients
@pytest.mark.slow
@pytest.mark.parametrize("mode,l0,l1", [("gas", 50.0, 75.0), ("gas", 50.0, 85.0), ("gas", 85.0, 35.0),
                                        ("diesel", 25.0, 75.0), ("diesel", 25.0, 100.0)])
def test_healthy_load_changes_stay_physical_and_quiet(mode, l0, l1):
    rate = load_protection_config()["load_acceptance"][f"{mode}_{'increase' if l1 > l0 else 'decrease'}"]
    dur = 10.0 + abs(l1 - l0) / rate + 30.0
    res = _run(mode, l0, duration=dur, steps=[LoadStep(5.0, l1)])
    df = res.to_pandas()
    assert df["turbine_inlet_temperature"].max() < 853.0
    assert df["turbine_outlet_temperature"].max() < 753.0
    assert df["turbine_outlet_temperature"].min() > 400.0
    assert df["max_cylinder_pressure"].max() < 200.0
    if mode == "gas":
        assert df["lambda"].min() > 1.7
    assert res.summary["alarms"] == []
    assert res.summary["detections"] == []
    # demanded and applied load both recorded; the engine took the demand along the ramp
    assert df["load_demanded"].iloc[-1] == l1 and df["load_applied"].iloc[-1] == pytest.approx(l1)
    assert (df["load_applied"] != df["load_demanded"]).any()
    assert res.summary["load_limited"] and res.summary["load_limited"][0]["demanded"] == l1


# --------------------------------------------------------------------- actuators without the EDS
@pytest.mark.parametrize("actuator,mode,value", [("gas_admission_valve", "gas", 10.0), ("fuel_rack", "diesel", 30.0),
                                                 ("waste_gate_valve", "gas", 90.0), ("gvu_valve", "gas", 30.0)])
def test_loop_watches_every_actuator(actuator, mode, value):
    res = _run(mode, 80.0, [FaultSpec(actuator, "hold", value, 5.0)], duration=20.0)
    act = [d for d in res.summary["detections"] if d["classification"] == "actuator_fault"]
    assert act and act[0]["signal"] == actuator


@pytest.mark.parametrize("mode", ["diesel", "gas"])
def test_frozen_boost_with_noise_on_top_is_found_when_the_load_moves(mode):
    """A frozen value with live noise on top: caught because it does not follow the load change."""
    res = _run(mode, 60.0, [FaultSpec("charge_air_pressure", "stuck", None, 10.0),
                            FaultSpec("charge_air_pressure", "noise", 0.012, 0.0)],
               duration=120.0, steps=[LoadStep(20.0, 90.0)])
    fails = _loop_failures(res, "charge_air_pressure")
    # judged once the expected value has settled after the loading ramp (gas 0.5 %/s: ends at 80 s)
    assert fails and fails[0]["kind"] in ("frozen", "discrepancy") and fails[0]["time"] < 105.0
    if mode == "diesel":
        df = res.to_pandas()
        assert abs(df["engine_speed"].iloc[-50:].mean() / 514.0 - 1.0) < 0.01


def test_engine_back_at_speed_after_a_frozen_boost_in_gas():
    """Gas mode, boost frozen low, no EDS: the air-fuel limiter holds the engine slow until the failure is found;
    on the substitute the EWG goes to the healthy engine's settled opening at the load (not the opening the
    frozen-low reading drove shut: a shut EWG raises the back pressure and the limiter then holds the engine
    ~1.5 % slow), and the engine is back at its speed."""
    res = _run("gas", 60.0, [FaultSpec("charge_air_pressure", "stuck", None, 10.0),
                             FaultSpec("charge_air_pressure", "noise", 0.012, 0.0)],
               duration=160.0, steps=[LoadStep(20.0, 90.0)])
    df = res.to_pandas()
    assert abs(df["engine_speed"].iloc[-50:].mean() / 514.0 - 1.0) < 0.01
