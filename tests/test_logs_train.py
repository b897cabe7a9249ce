"""A reference trained from a healthy log of varied operation, judged on held-out whole plateaus against the 1 % bar.

The log: 90 minutes of gas-mode operation with the campaign's sensor noise, a new demanded load every 5 minutes
(seeded uniform draw in 30-100 %), written as a 1 s instantaneous log of the built-in map; 20 % of the plateaus
(interior loads) are held out whole. ``benchmarks/bench_train_from_log.py`` measures the same on longer logs.
"""

from __future__ import annotations

import numpy as np
import pytest

from dftwin.faults.spec import FaultSpec
from dftwin.logs.train_from_log import train_from_log
from dftwin.logs.writer import write_log
from dftwin.operating_point import OperatingPoint
from dftwin.scenario import LoadStep, Scenario
from dftwin.uds.simulation import run_scenario

#: Campaign sensor noise (dftwin.campaign.draw NOISE_FRACTION x TYPICAL), standard deviation [signal unit].
NOISE = {"engine_speed": 0.1, "brake_power": 17.5, "charge_air_pressure": 0.012, "turbocharger_speed": 28.0,
         "turbine_inlet_temperature": 2.3, "charge_air_mass_flow": 0.056, "max_cylinder_pressure": 0.72,
         "charge_air_temperature": 0.64, "turbine_outlet_temperature": 1.9, "turbine_inlet_pressure": 0.011}

HOURS, PLATEAU, SEED = 1.5, 300.0, 4


@pytest.fixture(scope="module")
def coverage(tmp_path_factory):
    rng = np.random.default_rng(SEED)
    n = int(HOURS * 3600.0 // PLATEAU)
    loads = np.round(rng.uniform(30.0, 100.0, n), 1)
    sc = Scenario(name="healthy-varied", duration=HOURS * 3600.0, operating_point=OperatingPoint("gas", float(loads[0])),
                  uds_enabled=False, faults=tuple(FaultSpec(s, "noise", v, 0.0) for s, v in NOISE.items()),
                  load_steps=tuple(LoadStep(PLATEAU * i, float(ld)) for i, ld in enumerate(loads) if i), seed=SEED)
    d = tmp_path_factory.mktemp("healthy-log")
    run_scenario(sc, d / "run", show_progress=False)
    log = write_log(d / "run", "csv")
    return train_from_log(log, d / "run" / "tags.toml", d / "model", restarts=2, progress=False)


@pytest.mark.slow
def test_held_out_error_within_one_percent(coverage):
    assert "plateaus held out whole" in coverage["holdout"]
    held = coverage["heldout"]["2"]
    # every logged parameter that varies in gas mode is judged on the held-out plateaus
    assert len(held) == 19 and all(e["plateaus"] >= 3 for e in held.values())
    over = {o: round(e["max_abs_pct"], 2) for o, e in held.items() if e["max_abs_pct"] > 1.0}
    assert set(over) <= {"nox"}, over


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="gas-mode NOx: 1 s samples scatter 4-5 % (lambda under the governor's action, "
                                       "exponential flame-temperature law), 30 s window means 0.9-1 %, and its curve "
                                       "rises 28 % from 32 to 44 % load: held-out 2-5 %, see docs/logs.md")
def test_nox_held_out_error_within_one_percent(coverage):
    assert coverage["heldout"]["2"]["nox"]["max_abs_pct"] <= 1.0
