"""Drifts through the whole UDS loop (twin, ECS, EDS with the shipped reference model).

A control sensor drifting past its limit ends on its substitute, never on a correction factor; a
slower drift ends followed by the factor, its corrected reading near the truth."""

from __future__ import annotations

import numpy as np
import pytest

from dftwin.ddmodel.default import load_default_model
from dftwin.faults.spec import FaultSpec
from dftwin.operating_point import OperatingPoint
from dftwin.scenario import Scenario
from dftwin.uds.simulation import run_scenario

pytestmark = pytest.mark.slow


def _run(mode, load, fault, duration):
    sc = Scenario(name="drift", duration=duration, operating_point=OperatingPoint(mode, load), uds_enabled=True,
                  faults=(fault,))
    return run_scenario(sc, None, show_progress=False, model=load_default_model())


def test_speed_drift_past_its_limit_ends_on_the_backup_pickups():
    """-0.05 %/s from 10 s: recognised as a drift, then failed at 5 %: the governor runs on the pickups' vote,
    no factor on the speed sensor at the end, the true speed back at its setpoint."""
    res = _run("diesel", 75.0, FaultSpec("engine_speed", "drift", -0.0005 * 514.0, 10.0), 150.0)
    s = res.summary
    dets = [d for d in s["detections"] if d["signal"] == "engine_speed"]
    kinds = [(d["classification"], d.get("kind")) for d in dets]
    assert ("sensor_abnormality", "drift") in kinds and ("sensor_failure", "drift") in kinds
    fail_t = next(d["time"] for d in dets if d["classification"] == "sensor_failure")
    assert all(c["time"] < fail_t for c in s["corrections"] if c["signal"] == "engine_speed")
    assert "engine_speed" not in s["correction_factors"]
    assert s["control_sensor_status"]["engine_speed"] == "failed"
    assert s["drifts"]["engine_speed"]["state"] == "failed"
    assert abs(s["drifts"]["engine_speed"]["rate_pct_per_s"] / -0.05 - 1.0) < 0.3
    assert any(e["kind"] == "substitute" and e["signal"] == "engine_speed" for e in res.events)
    df = res.to_pandas()
    last = df.index >= df.index[-1] - 10.0
    assert abs(df["engine_speed"][last].mean() / 514.0 - 1.0) < 0.005
    assert abs(np.mean(df["engine_speed_corrected"][last] / df["engine_speed"][last]) - 1.0) < 0.003


def test_slow_boost_drift_is_corrected_towards_the_truth_and_never_failed():
    """+0.02 %/s in diesel (2.4 % by the end, inside the 5 % limit): at most one drift detection, no failure, the
    corrected boost closer to the truth than the raw reading by more than 1 % point at the end (measured 0.85 %
    left: the drift is recognised only at its second conclusive estimate, late in this run)."""
    res = _run("diesel", 75.0, FaultSpec("charge_air_pressure", "drift", 0.0002 * 3.3, 10.0), 130.0)
    s = res.summary
    assert [d.get("kind") for d in s["detections"] if d["signal"] == "charge_air_pressure"].count("drift") <= 1
    assert not [d for d in s["detections"] if d["classification"] == "sensor_failure"]
    df = res.to_pandas()
    last = df.index >= df.index[-1] - 10.0
    err = float(np.mean(df["charge_air_pressure_corrected"][last] / df["charge_air_pressure"][last]) - 1.0)
    raw = float(np.mean(df["charge_air_pressure_measured"][last] / df["charge_air_pressure"][last]) - 1.0)
    assert abs(err) < abs(raw) - 0.01
