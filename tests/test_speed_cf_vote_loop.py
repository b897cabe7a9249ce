"""Closed loop: no CF on an engine speed reading the independent pickups contradict (issue #8).

Campaign seed 2028 C2028-0993 (engine_speed delayed 21.64 s from 25.92 s, diesel 68.1 %): the EDS put
CF 1.0105 on the delayed reading at 59.0 s before the supervisor found it hunting. A true gain
(C2028-0018, -6.81 %) and offset (C2028-0051, +7.47 %) must keep their CF, now at the pickups' factor.
"""

from __future__ import annotations

import pytest

from dftwin.campaign.draw import draw_cases
from dftwin.campaign.run import run_case


def _run(case_id: str, seed: int = 2028) -> dict:
    c = [x for x in draw_cases(1000, seed=seed) if x.id == case_id][0]
    return run_case(c)


def test_delayed_speed_reading_gets_no_cf_and_fails_against_the_pickups():
    row = _run("C2028-0993")
    assert not row["crash"], row["crash_reason"]
    assert not [c for c in row["corrections"] if c["signal"] == "engine_speed"], row["eds_said"]
    assert row["wrong_corrections"] == []
    assert "sensor_failure:engine_speed" in row["classifications"], row["eds_said"]
    assert row["first_isolated"] == "engine_speed" and row["isolated_ok"]


@pytest.mark.parametrize("case_id", ["C2028-0018", "C2028-0051"])
def test_true_speed_gain_and_offset_keep_their_cf(case_id):
    row = _run(case_id)
    cfs = [c for c in row["corrections"] if c["signal"] == "engine_speed"]
    assert cfs, row["eds_said"]
    assert row["wrong_corrections"] == [] and row["missing_cf"] == 0
    assert "sensor_failure:engine_speed" not in row["classifications"], row["eds_said"]
    err = row["per_sensor_err"]["engine_speed"]
    # the factor is the pickups' vote / reading: the corrected reading within 0.1 % of the shaft
    assert abs(err["corrected_err_pct"]) < 0.1 < abs(err["measured_err_pct"])
