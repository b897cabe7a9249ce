"""A boost reading delayed by 22 s in gas mode must not earn a correction factor in the EWG test.

Campaign seed 2027, run C2027-0237 (gas, 59.7 % load, constant demand, boost transmitter delayed by
22.21 s from 17.1 s): with the EWG imposed at its reference opening the true boost moves at once, the
delayed reading follows 22 s later; a test that waits long enough sees the late reading arrive as a
"bias" and corrected it with 0.958 (a wrong factor: a delay is not a bias). The EWG test gives up
after its ordinary window instead (docs/eds.md "EWG test")."""

import pytest

CASE = {"id": "C2027-0237", "family": "delay", "desc": "charge_air_pressure delay 22.21 s", "mode": "gas",
        "load": 59.7, "conditions": {"ambient_temperature": 303.72, "air_cooler_coolant_temperature": 309.23,
                                     "gvu_gas_pressure": 5.976, "diesel_lhv": 42.6, "gas_lhv": 48.52},
        "duration": 150.0,
        "faults": [{"signal": "charge_air_pressure", "kind": "delay", "value": 22.21, "start": 17.12, "scale": "abs"}],
        "steps": [], "degradations": [],
        "truth": {"kind": "nonbias", "signals": ["charge_air_pressure"], "onset": 17.12, "cf": False,
                  "magnitude": 0.0, "bias": False, "component": None},
        "noise": True, "noise_after_stuck": False, "seed": 1494407082}


@pytest.mark.slow
def test_no_factor_on_a_boost_reading_delayed_22_s_in_gas():
    from dftwin.campaign.run import run_case

    row = run_case(CASE)
    assert not row["crash"], row["crash_reason"]
    assert row["n_wrong_corrections"] == 0, row["corrections"]
    assert not [c for c in row["corrections"] if c["signal"] == "charge_air_pressure"], row["corrections"]
