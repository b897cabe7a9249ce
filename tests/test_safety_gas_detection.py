"""Gas detection in the ventilated double-walled gas pipe, the 20 % LEL alarm and the GVU mass balance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dftwin.errors import DftwinInputError
from dftwin.safety.ess import GasSafety
from dftwin.safety.gas_detection import (
    AnnularSpaceGasDetector,
    GasLeakAlarm,
    GasLeakMonitor,
    GvuFlowBalance,
    annular_space_concentration,
)
from dftwin.safety.limits import load_ess_config, load_gas_detection_config

CFG = load_gas_detection_config()
DT = 0.02
Q_FAN = CFG.air_changes_per_hour * CFG.annular_volume / 3600.0  # m3/s


def test_config_numbers_and_sources():
    assert CFG.alarm_lel == 20.0 and load_ess_config().lel_limit == 40.0  # IGF Code 15.8.3
    assert CFG.air_changes_per_hour == 30.0  # IGF Code 9.6.1.2
    for key in ("gas_leak.alarm_lel", "double_wall_ventilation.annular_volume", "gvu_flow_balance.relative"):
        assert CFG.source[key]


@given(st.floats(0.0, 1.0), st.floats(1e-4, 1.0))
def test_steady_concentration_is_a_fraction_and_monotone(leak, q_fan):
    c = annular_space_concentration(leak, q_fan, CFG.gas_density)
    assert 0.0 <= c <= 1.0
    assert annular_space_concentration(leak * 1.1 + 1e-9, q_fan, CFG.gas_density) >= c


def test_steady_concentration_physics():
    q = 0.5 * Q_FAN * CFG.gas_density  # half the fan's volume flow as gas
    assert annular_space_concentration(q, Q_FAN, CFG.gas_density) == pytest.approx(0.5)
    assert annular_space_concentration(10 * q, Q_FAN, CFG.gas_density) == 1.0  # more than the fan draws
    np.testing.assert_allclose(annular_space_concentration(np.array([0.0, q]), Q_FAN, CFG.gas_density), [0.0, 0.5])


def test_detector_settles_on_the_steady_reading_with_the_fill_time():
    leak = 0.2 * Q_FAN * CFG.gas_density * (CFG.lel / 100.0)  # steady 20 % LEL... of a 0.2 fraction of LEL
    d = AnnularSpaceGasDetector()
    tau_fill = CFG.annular_volume / Q_FAN  # s (1 / ACH = 120 s)
    for _ in range(int(round(tau_fill / DT))):
        d.update(leak, DT)
    steady = d.steady_reading(leak)
    assert steady == pytest.approx(20.0, rel=1e-9)
    # one fill time: 1 - 1/e of the way, less the detector lag
    assert 0.55 * steady < d.reading < (1.0 - math.exp(-1.0)) * steady
    for _ in range(int(round(6 * tau_fill / DT))):
        d.update(leak, DT)
    assert d.reading == pytest.approx(steady, rel=1e-3)
    for _ in range(int(round(6 * tau_fill / DT))):
        d.update(0.0, DT)  # leak stopped: the ventilation clears the space
    assert d.reading < 0.01 * steady


@pytest.mark.parametrize("leak", [0.01, 0.02, 0.08, 0.3])
def test_a_leak_of_the_campaign_range_passes_both_levels_within_seconds(leak):
    """Every leak above the fan's 3.3 g/s fills the annular space: alarm and trip level within 5 s."""
    d = AnnularSpaceGasDetector()
    t = 0.0
    t20 = t40 = None
    while t < 10.0:
        t += DT
        r = d.update(leak, DT)
        t20 = t if (t20 is None and r > CFG.alarm_lel) else t20
        t40 = t if (t40 is None and r > load_ess_config().lel_limit) else t40
    assert t20 is not None and t40 is not None and t20 < t40 < 5.0


def test_reading_stays_in_the_detector_range():
    d = AnnularSpaceGasDetector()
    for _ in range(5000):
        d.update(5.0, DT)
    assert d.reading <= CFG.detector_range + 1e-9


def test_alarm_delay_hysteresis_and_off_delay():
    a = GasLeakAlarm()
    t, states = 0.0, []
    for r in [25.0] * int(CFG.alarm_delay / DT + 2) + [18.0] * 400 + [14.0] * int(CFG.alarm_clear_delay / DT + 2):
        t += DT
        s = a.update(t, r)
        if s:
            states.append((round(t, 2), s))
    assert [s for _, s in states] == ["raised", "cleared"]  # 18 % LEL is inside the hysteresis: no chattering
    assert states[0][0] == pytest.approx(DT + CFG.alarm_delay, abs=1e-6)


def test_alarm_ignores_a_short_excursion():
    a = GasLeakAlarm()
    seq = [30.0] * int(0.5 * CFG.alarm_delay / DT) + [0.0] * 10
    assert all(a.update((k + 1) * DT, r) is None for k, r in enumerate(seq))


def _balance(leak, seconds=40.0, p_noise=0.0045, seed=1, ramp=0.0):
    storage = 0.382  # kg/bar: 0.6 m3 of methane at 303 K
    b = GvuFlowBalance(storage, seed=seed)
    rng = np.random.default_rng(seed)
    adm, p = 0.3, 4.6
    hit = None
    for k in range(int(seconds / DT)):
        t = k * DT
        dp = ramp * DT  # manifold pressure change: the GVU delivers the stored gas too
        gvu = adm + leak + storage * ramp
        p += dp
        if b.update(t, b.metered(gvu), adm, p + p_noise * rng.standard_normal(), True) and hit is None:
            hit = t
    return hit, b


def test_balance_finds_a_leak_downstream_of_the_gvu():
    hit, b = _balance(0.02)
    assert hit is not None and hit <= 2 * CFG.balance_window + CFG.balance_delay + 1e-6
    assert b.last[0] == pytest.approx(0.02, abs=0.002)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.floats(-0.05, 0.05))
def test_balance_quiet_without_a_leak(seed, ramp):
    """Meter and pressure noise and a manifold pressure ramp [bar/s] (gas stored) leave it quiet."""
    hit, b = _balance(0.0, seed=seed, ramp=ramp)
    assert hit is None and abs(b.last[0]) < 0.5 * b.last[2]


def test_monitor_reports_one_detection_per_leak():
    m = GasLeakMonitor(0.382, seed=2)
    found = []
    for k in range(int(60.0 / DT)):
        t = k * DT
        leak = 0.02 if t >= 5.0 else 0.0
        found += m.update(t, DT, leak, gas_mode=True, gvu_flow=0.3 + leak, admitted=0.3, manifold_pressure=4.6)
    whats = [f["what"] for f in found]
    assert whats[0] == "alarm_raised" and "flow_imbalance" in whats
    assert sum(f["detection"] for f in found) == 1
    assert "leak downstream of the GVU" in found[0]["message"]


def test_ess_trips_on_the_detector_reading():
    ess = GasSafety()
    ok = {"gas_manifold_pressure": 4.6, "charge_air_pressure": 3.4, "lambda": 2.1}
    sp = {"gas_manifold_pressure_setpoint": 4.6}
    ev = []
    for k in range(200):
        ev += ess.update(k * DT, ok, mode="gas", setpoints=sp, lel=45.0, load=75.0)
    assert len(ev) == 1 and ev[0]["condition"] == "gas_leak" and ev[0]["time"] == pytest.approx(load_ess_config().leak_delay)
    ess2 = GasSafety()
    assert all(ess2.update(k * DT, ok, mode="gas", setpoints=sp, lel=35.0, load=75.0) == [] for k in range(200))


@pytest.mark.parametrize("valve", ["gas_admission_valve", "gvu_valve"])
def test_ess_trips_on_a_gas_valve_fault(valve):
    ess = GasSafety()
    ok = {"gas_manifold_pressure": 4.6, "charge_air_pressure": 3.4, "lambda": 2.1}
    ev = ess.update(1.0, ok, mode="gas", setpoints={"gas_manifold_pressure_setpoint": 4.6}, valve_faults={valve})
    assert len(ev) == 1 and ev[0]["condition"] == "gas_valve_fault" and ev[0]["signal"] == valve
    ess2 = GasSafety()
    assert ess2.update(1.0, ok, mode="gas", setpoints={"gas_manifold_pressure_setpoint": 4.6},
                       valve_faults={"waste_gate_valve", "fuel_rack"}) == []


def test_alarm_level_must_be_below_the_trip(tmp_path):
    from importlib import resources

    text = resources.files("dftwin.data").joinpath("ess.toml").read_text(encoding="utf-8")
    f = tmp_path / "ess.toml"
    f.write_text(text.replace("alarm_lel = 20.0", "alarm_lel = 45.0"), encoding="utf-8")
    with pytest.raises(DftwinInputError, match="alarm_lel"):
        load_gas_detection_config(f)
    f.write_text(text.replace("annular_volume = 0.6", "annular_volume = 0.0"), encoding="utf-8")
    with pytest.raises(DftwinInputError, match="annular_volume"):
        load_gas_detection_config(f)
