"""The gas valves under the EDS: a held GVU valve or gas admission valve is one actuator fault, a gas trip, no CF.

With the EDS running, the ECS's own actuator watch still judges the valves (safety must not wait for the
diagnostics); the EDS's monitor sees the same command/position pairs and suspends its corrections while the
error lasts; the summary names the actuator once.
"""

from __future__ import annotations

import pytest

from dftwin.faults.spec import FaultSpec, LoadStep
from dftwin.operating_point import OperatingPoint
from dftwin.scenario import Scenario
from dftwin.uds.simulation import run_scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def model():
    from dftwin.ddmodel.default import load_default_model

    return load_default_model()


@pytest.mark.parametrize("actuator,value,load,steps", [
    ("gvu_valve", 30.0, 90.0, ()),
    ("gvu_valve", None, 60.0, (LoadStep(40.0, 90.0),)),
    ("gas_admission_valve", 10.0, 75.0, ()),
])
def test_held_gas_valve_under_the_eds(model, actuator, value, load, steps):
    noise = tuple(FaultSpec(s, "noise", v, 0.0) for s, v in
                  (("engine_speed", 0.1), ("charge_air_pressure", 0.012), ("gas_manifold_pressure", 0.0045)))
    sc = Scenario(name="t", duration=70.0, operating_point=OperatingPoint("gas", load), uds_enabled=True,
                  faults=(FaultSpec(actuator, "hold", value, 20.0),) + noise, load_steps=steps)
    res = run_scenario(sc, model=model, show_progress=False)
    s = res.summary
    act = [d for d in s["detections"] if d["classification"] == "actuator_fault" and d["signal"] == actuator
           and d.get("kind") != "lag"]
    assert len(act) == 1, s["detections"]
    assert not [d for d in s["detections"] if d["classification"] in ("sensor_failure", "sensor_abnormality")]
    assert s["corrections"] == []
    trips = [e for e in res.events if e.get("kind") == "gas_trip"]
    assert trips and trips[0]["time"] >= 20.0 and s["final_mode"] == "diesel"
    n = res.data[:, 1 + res.columns.index("engine_speed")]
    assert n.min() > 0.9 * 514.0 and n.max() < 1.1 * 514.0
