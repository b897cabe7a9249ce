"""Healthy operation is quiet, closed loop (issue 8 item 5), and real faults are still found.

* Healthy gas engines at low load, around the scavenging onset (22-27 %), several seeds and
  conditions: no detection at all (campaign seed 2028 C2028-0032: gas 23.9 %, a formal
  "charge_air_mass_flow (noise)" at 90.9 s before eds.toml [failure.noise.process_sigma_by_load]).
* A +32.9 % gain on the governor's speed pickup at 93.9 % diesel load (C2028-0504): the pickup is a
  failed sensor, the healthy fuel rack and boost transmitter get no verdict.
* The waste gate held at 80 % open at 72 % gas load (adversarial PF8-08): the waste gate is the
  actuator fault; no "fuel_rack hunting" while the limiter load share recovers the engine.
* A noisy charge air mass flow transmitter and a delayed fuel rack are still found.
"""

from __future__ import annotations

import pytest

from dftwin.campaign.draw import CampaignCase
from dftwin.campaign.run import run_case


def _case(id_, mode, load, cond, faults=(), steps=(), duration=150.0, seed=1, truth=None):
    c = {"ambient_temperature": cond[0], "air_cooler_coolant_temperature": cond[1], "gvu_gas_pressure": 5.94,
         "diesel_lhv": 42.6 if mode == "gas" else 43.95, "gas_lhv": 47.4 if mode == "gas" else 50.0}
    return CampaignCase(id=id_, family="test", desc=id_, mode=mode, load=load, conditions=c, duration=duration,
                        faults=tuple(faults), steps=tuple(steps),
                        truth=truth or {"kind": "healthy", "signals": [], "onset": None}, noise=True, seed=seed)


def _said(row):
    return [tuple(x.split(":", 1)) for x in row["classifications"]]


@pytest.mark.slow
@pytest.mark.parametrize("load,cond,seed,duration", [(23.9, (303.61, 299.98), 416373986, 150.0),
                                                     (24.8, (298.1, 298.1), 11, 120.0),
                                                     (22.7, (318.1, 311.1), 12, 120.0)])
def test_healthy_gas_engine_at_the_scavenging_onset_is_quiet(load, cond, seed, duration):
    row = run_case(_case("onset", "gas", load, cond, seed=seed, duration=duration))
    assert row["classifications"] == [], row["eds_said"]
    assert not row["false_any"], row["eds_said"]


@pytest.mark.slow
def test_failed_speed_pickup_leaves_the_fuel_rack_and_the_boost_alone():
    f = {"signal": "engine_speed", "kind": "gain", "value": 1.329, "start": 18.55, "scale": "abs"}
    row = run_case(_case("gain", "diesel", 93.9, (303.73, 310.18), [f], duration=60.0, seed=1153986099,
                         truth={"kind": "sensor", "signals": ["engine_speed"], "onset": 18.55, "cf": True,
                                "magnitude": 0.329, "bias": True}))
    said = _said(row)
    assert ("sensor_failure", "engine_speed") in said, row["eds_said"]
    assert all(sig == "engine_speed" for _, sig in said), row["eds_said"]


@pytest.mark.slow
def test_waste_gate_held_open_is_no_fuel_rack_hunting():
    f = {"signal": "waste_gate_valve", "kind": "hold", "value": 80.0, "start": 20.0, "scale": "abs"}
    row = run_case(_case("ewg", "gas", 72.0, (315.42, 303.0), [f], duration=90.0, seed=2561773357,
                         truth={"kind": "actuator", "signals": ["waste_gate_valve"], "onset": 20.0}))
    said = _said(row)
    assert ("actuator_fault", "waste_gate_valve") in said, row["eds_said"]
    assert ("actuator_fault", "fuel_rack") not in said, row["eds_said"]


@pytest.mark.slow
@pytest.mark.parametrize("load,frac", [(58.3, 0.01), (25.0, 0.03)])
def test_a_noisy_mass_flow_transmitter_is_still_found(load, frac):
    f = {"signal": "charge_air_mass_flow", "kind": "noise", "value": frac, "start": 24.0, "scale": "rel"}
    row = run_case(_case("noise", "gas", load, (298.77, 301.59), [f], duration=120.0, seed=388608882,
                         truth={"kind": "nonbias", "signals": ["charge_air_mass_flow"], "onset": 24.0}))
    assert "sensor_failure:charge_air_mass_flow" in row["classifications"], row["eds_said"]


@pytest.mark.slow
def test_a_delayed_fuel_rack_is_still_found():
    f = {"signal": "fuel_rack", "kind": "delay", "value": 1.0, "start": 20.0, "scale": "abs"}
    row = run_case(_case("rack", "diesel", 60.0, (306.68, 305.44), [f], steps=[(40.0, 80.0)], duration=80.0, seed=5,
                         truth={"kind": "actuator", "signals": ["fuel_rack"], "onset": 20.0}))
    assert "actuator_fault:fuel_rack" in row["classifications"], row["eds_said"]
