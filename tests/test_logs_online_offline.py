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
    # a speed offset: the governor's response and the slow loops settle for tens of seconds after the onset (the
    # family of bench_logs seed 11 C11-0025, -3.7 % at 50 % gas and hot conditions, whose first offline factor was
    # 1.4 % off online's while the window's unsettled term looked at its last 3 s only; at these conditions both
    # versions agree, the case itself is re-measured in docs/logs.md)
    "speed-offset-gas": ("gas", 50.0, FaultSpec("engine_speed", "offset", -19.0, 26.7)),
    # beyond the ECS's 10 % discrepancy from the independent pickups: online a control sensor failure (the ECS
    # runs on the vote, the engine stays healthy); offline the logged backup pickup and generator speed show it
    "speed-gain-beyond-discrepancy-gas": ("gas", 62.0, FaultSpec("engine_speed", "gain", 0.87, 24.0)),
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


def test_discrepancy_findings_on_the_grid():
    """The governor pickup 12 % below the agreeing independent pickups on 3 grid points is failed; 2 are not
    (clock skew between channels during a fast transient), nor a split between the independent pickups."""
    import numpy as np

    from dftwin.logs.align import AlignedLog
    from dftwin.logs.diagnose import discrepancy_findings

    def grid(n_speed, backup, gen):
        t = np.arange(len(n_speed), dtype=float)
        vals = {"engine_speed": np.asarray(n_speed, float), "backup_speed": np.asarray(backup, float),
                "generator_speed": np.asarray(gen, float)}
        return AlignedLog(t0=0.0, time=t, interval=1.0, values=vals, bad={k: np.zeros(t.size, bool) for k in vals},
                          quality={}, statistic="inst", source="test")

    ok = [514.0] * 10
    three = grid([514.0] * 4 + [452.0] * 3 + [514.0] * 3, ok, ok)
    f = discrepancy_findings(three)
    assert len(f) == 1 and f[0]["kind"] == "discrepancy" and f[0]["signal"] == "engine_speed"
    assert f[0]["time"] == 6.0 and abs(f[0]["deviation"] + 0.1206) < 1e-3
    assert discrepancy_findings(grid([514.0] * 4 + [452.0] * 2 + [514.0] * 4, ok, ok)) == []
    # the independent pickups disagree (one of them is wrong): no vote, nothing judged
    assert discrepancy_findings(grid([452.0] * 10, ok, [470.0] * 10)) == []
    # a log without the independent pickups: the check cannot run
    two = grid([452.0] * 10, ok, ok)
    del two.values["generator_speed"]
    assert discrepancy_findings(two) == []
