"""Offline verdicts match online ones: the same faulty scenarios run with the UDS (online) and, with the UDS
disabled, written as a 1 s instantaneous log (``dftwin simulate ... --log csv --log-interval 1``) and diagnosed.

The same sensors must be flagged with the same classification, and every first correction factor present on
both sides must agree within 0.5 %. The scenarios span the fault kinds the campaign draws (gain, offset, drift,
stuck), control and monitoring sensors, and both modes, with the campaign's sensor noise. (The boost
transmitter in gas mode is not among them: its online factor comes from the on-engine waste-gate test, which a
log cannot repeat; docs/logs.md.)
"""

from __future__ import annotations

import dataclasses

import pytest

from dftwin.faults.spec import FaultSpec
from dftwin.logs.compare import compare_verdicts, offline_verdicts, online_verdicts
from dftwin.logs.diagnose import diagnose_log
from dftwin.logs.writer import write_log
from dftwin.operating_point import OperatingPoint
from dftwin.scenario import Scenario
from dftwin.uds.simulation import run_scenario

#: Campaign sensor noise (dftwin.campaign.draw NOISE_FRACTION x TYPICAL), standard deviation [signal unit].
NOISE = {"engine_speed": 0.1, "brake_power": 17.5, "charge_air_pressure": 0.012, "turbocharger_speed": 28.0,
         "turbine_inlet_temperature": 2.3, "charge_air_mass_flow": 0.056, "max_cylinder_pressure": 0.72,
         "charge_air_temperature": 0.64, "turbine_outlet_temperature": 1.9, "turbine_inlet_pressure": 0.011}

CASES = {
    "speed-gain-gas": ("gas", 70.0, FaultSpec("engine_speed", "gain", 0.97, 20.0)),
    "tit-offset-diesel": ("diesel", 75.0, FaultSpec("turbine_inlet_temperature", "offset", 25.0, 20.0)),
    "cat-drift-diesel": ("diesel", 45.0, FaultSpec("charge_air_temperature", "drift", 0.08, 20.0)),
    "tc-speed-stuck-gas": ("gas", 80.0, FaultSpec("turbocharger_speed", "stuck", None, 30.0)),
    "flow-gain-gas": ("gas", 55.0, FaultSpec("charge_air_mass_flow", "gain", 1.05, 20.0)),
}


@pytest.fixture(scope="module")
def model():
    from dftwin.ddmodel.default import load_default_model

    return load_default_model()


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_offline_verdict_matches_online(name, model, tmp_path):
    mode, load, fault = CASES[name]
    noise = tuple(FaultSpec(s, "noise", v, 0.0) for s, v in NOISE.items())
    sc = Scenario(name=name, duration=150.0, operating_point=OperatingPoint(mode, load), uds_enabled=True,
                  faults=noise + (fault,), seed=11)
    online = online_verdicts(run_scenario(sc, None, model=model, show_progress=False).summary, fault.start)
    run = tmp_path / "run"
    run_scenario(dataclasses.replace(sc, uds_enabled=False), run, show_progress=False)
    log = write_log(run, "csv", interval=1.0, statistic="inst", seed=5)
    offline = offline_verdicts(diagnose_log(log, run / "tags.toml", tmp_path / "diag", model=model,
                                            figures=False, progress=False).summary)
    cmp = compare_verdicts(online, offline, rel_tol=0.005)
    # the injected sensor is what both name
    assert fault.signal in {k[0] for k in online}, online
    assert cmp["same_sensors"], (online, offline)
    assert cmp["cf_within"], cmp["cf"]
