"""Sensor biases around a load step, and healthy load steps, through the whole UDS loop.

Campaign seed 2028, C2028-0133: a -5.85 % boost gain from 42.88 s, during a gas load step 55.9 ->
90.1 % at 40.16 s (hot engine room, 316.8 K): the gas loading ramp (0.5 %/s, protection.toml
[load_acceptance]) ends at 108.6 s, and the EDS judged nothing for 40 s after it
(eds.toml settle_after_load_change gas): no detection by the end of the 150 s run. Now the bias
is confirmed on the settling engine (eds/settling.py) and corrected by the EWG test ~20 s after
the ramp. The other side, which matters as much: healthy load steps of 5-35 % every 30 s, with the
campaign's sensor noise, in both modes at the hot and cold Table 2 corners, over 300 s: no
detection, no correction factor, no EWG imposition, no warning.
"""

import dataclasses

import numpy as np
import pytest

_HEALTHY = {"kind": "healthy", "signals": [], "onset": None, "cf": False, "magnitude": 0.0, "bias": False,
            "component": None}


def _drawn(case_id, seed=2028):
    from dftwin.campaign.draw import draw_cases

    return [c for c in draw_cases(1000, seed=seed) if c.id == case_id][0]


@pytest.mark.slow
def test_boost_gain_during_a_gas_load_step_is_corrected():
    from dftwin.campaign.run import run_case

    case = _drawn("C2028-0133")
    assert case.family == "load_step" and case.mode == "gas"
    row = run_case(case)
    assert row["detected"] and row["isolated_ok"], row["eds_said"]
    cfs = [c for c in row["corrections"] if c["signal"] == "charge_air_pressure"]
    assert cfs, row["eds_said"]
    truth = 1.0 / 0.9415  # the gain of the case
    assert abs(cfs[-1]["factor"] / truth - 1.0) < 0.01
    assert row["n_wrong_corrections"] == 0 and row["spurious_failures"] == []
    # no sensor failure either (the ECS boost follow check once failed the corrected reading as frozen)
    assert not [c for c in row["classifications"] if c.startswith("sensor_failure")], row["classifications"]
    assert row["missing_cf"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("case_id", ["C2028-0133", "C2028-0655"])
def test_the_same_load_step_without_the_bias_says_nothing(case_id):
    """C2028-0133 (gas, hot) and C2028-0655 (diesel 40.5 -> 75.5 %: its 35 s ramp outlasted the lag
    monitor's 30 s load-change window, and the next window 'between load changes' took the end of the
    ramp for a boost reading 1 s late)."""
    from dftwin.campaign.run import run_case

    case = _drawn(case_id)
    row = run_case(dataclasses.replace(case, id=case.id + "-healthy", family="healthy_profile", faults=(), truth=_HEALTHY))
    assert not row["false_any"], row["eds_said"]
    assert row["n_detections"] == 0 and row["n_corrections"] == 0 and row["n_ewg_imposed"] == 0


_CORNERS = {"hot": {"ambient_temperature": 318.1, "air_cooler_coolant_temperature": 311.1},
            "cold": {"ambient_temperature": 298.1, "air_cooler_coolant_temperature": 298.1}}


def _healthy_steps(mode, corner, seed, duration=300.0):
    """Load steps of 5-35 % every 30 s from a load in 30-95 %, the campaign's noise, a Table 2 corner."""
    from dftwin.campaign.draw import CampaignCase, _step

    rng = np.random.default_rng(seed)
    load = round(float(rng.uniform(30.0, 95.0)), 1)
    steps, cur, t = [], load, 30.0
    while t < duration - 1e-9:
        cur = _step(rng, cur, size=(5.0, 35.0))
        steps.append((t, cur))
        t += 30.0
    c = dict(_CORNERS[corner])
    c.update(gvu_gas_pressure=5.92, gas_lhv=50.0, diesel_lhv=44.0) if mode == "diesel" else \
        c.update(gvu_gas_pressure=5.96, gas_lhv=47.5, diesel_lhv=42.6)
    return CampaignCase(id=f"steps-{mode}-{corner}-{seed}", family="healthy_profile", desc=f"{load} {steps}",
                        mode=mode, load=load, conditions=c, duration=duration, steps=tuple(steps), truth=_HEALTHY,
                        seed=seed)


@pytest.mark.slow
@pytest.mark.parametrize("mode, corner, seed", [("gas", "hot", 2), ("gas", "cold", 3), ("diesel", "hot", 2),
                                                ("diesel", "cold", 3)])
def test_healthy_load_steps_every_30_s_say_nothing(mode, corner, seed):
    from dftwin.campaign.run import run_case

    row = run_case(_healthy_steps(mode, corner, seed))
    assert row["completed"] and not row["crash"], row.get("crash_reason")
    assert row["n_detections"] == 0 and row["n_corrections"] == 0 and row["n_ewg_imposed"] == 0, row["eds_said"]
    assert row["n_unexplained"] == 0 and row["n_alarms"] == 0 and not row["false_any"], row["eds_said"]


@pytest.mark.slow
def test_boost_offset_after_a_gas_down_step_keeps_its_factor_through_the_ewg_test():
    """Campaign seed 13, C13-0367: +7.7 % boost offset during a gas ramp 86.4 -> 67.7 %. The EWG test
    ~15 s after the ramp shows the bias on the reading; the ECS follow check, judging 40 s across the
    ramp and the test, took that for a reading that does not follow and failed it as frozen. The check
    restarts its span when the EWG test starts and ends (control/sensor_validation.restart_follow)."""
    from dftwin.campaign.run import run_case

    row = run_case(_drawn("C13-0367", seed=13))
    assert row["isolated_ok"] and row["missing_cf"] == 0, row["eds_said"]
    assert not [c for c in row["classifications"] if c.startswith("sensor_failure")], row["classifications"]
    err = row["per_sensor_err"]["charge_air_pressure"]
    assert abs(err["corrected_err_pct"]) < 1.0 and abs(err["measured_err_pct"]) > 5.0
    assert row["n_wrong_corrections"] == 0
