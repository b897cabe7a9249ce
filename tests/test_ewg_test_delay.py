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


#: campaign seed 3001, run C3001-0093: gas 51.7 %, hot corner, boost transmitter delayed by 11.84 s from 17.5 s.
#: The EWG test found the reading late at 92.5 s and handed the EWG back to its controller on the late reading;
#: the loop then oscillated through its 12 s dead time until lambda 1.54 tripped gas at 124 s (1 057 K on the
#: transfer). A late control reading is not fit to close a loop: the ECS takes the boost substitute.
CASE_LATE_LOOP = {
    "id": "C3001-0093", "family": "delay", "desc": "charge_air_pressure delay 11.84 s", "mode": "gas", "load": 51.7,
    "conditions": {"ambient_temperature": 315.98, "air_cooler_coolant_temperature": 310.6, "gvu_gas_pressure": 5.976,
                   "diesel_lhv": 42.6, "gas_lhv": 48.91},
    "duration": 150.0,
    "faults": [{"signal": "charge_air_pressure", "kind": "delay", "value": 11.84, "start": 17.52, "scale": "abs"}],
    "steps": [], "degradations": [],
    "truth": {"kind": "nonbias", "signals": ["charge_air_pressure"], "onset": 17.52, "cf": False, "magnitude": 0.0,
              "bias": False, "component": None},
    "noise": True, "noise_after_stuck": False, "seed": 1038590809}


@pytest.mark.slow
def test_a_boost_reading_found_late_puts_the_ewg_on_the_substitute():
    from dftwin.campaign.run import run_case

    row = run_case(CASE_LATE_LOOP)
    assert not row["crash"], row["crash_reason"]
    assert "sensor_abnormality:charge_air_pressure" in row["classifications"], row["eds_said"]
    assert "charge_air_pressure:alarm" in row["alarms"], row["alarms"]  # the sensor failure alarm of the substitute
    assert not row["trip"] and row["final_mode"] == "gas", row["eds_said"]
    assert row["tit_max_K"] < 900.0
    assert not row["corrections"], row["corrections"]
