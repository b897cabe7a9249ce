"""The excess-noise test follows the healthy process noise over the load range (eds/noise_check.py).

In gas mode near the scavenging onset (22-27 % load) the charge air mass flow flickers by 0.7-0.85 x
its transmitter class noise (the ellipse law of the scavenge flow at a near-zero pressure drop): a
healthy engine there got a formal noise failure (campaign seed 2028 C2028-0032, gas 23.9 %). The
table ``[failure.noise.process_sigma_by_load]`` (measured: ``python -m dftwin.eds.measure_process_noise``)
gives the test that fluctuation at the load it judges; elsewhere the test keeps its sensitivity.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dftwin.eds.config import load_eds_config
from dftwin.eds.noise_check import NoiseVarianceTest, ProcessNoiseByLoad, noise_test_from_config
from dftwin.errors import DataFileError

CFG = load_eds_config()
NAMES = list(CFG.raw["residuals"]["noise"])
CLASS = np.array([CFG.raw["residuals"]["noise"][n] for n in NAMES])
MF = NAMES.index("charge_air_mass_flow")


def _test():
    return noise_test_from_config(NAMES, CLASS, CFG)


def test_the_envelope_has_no_dip_between_grid_loads_and_holds_the_band():
    p = ProcessNoiseByLoad(["x"], [1.0], {"x": 0.1}, loads=[10.0, 20.0, 30.0], tables={"gas": {"x": [0.0, 2.0, 0.0]}},
                           load_band=2.0)
    assert p.process("gas", 15.0)[0] == 2.0       # bracketed by 10 and 20: the larger
    assert p.process("gas", 21.9)[0] == 2.0       # within the band of 20
    assert p.process("gas", 25.0)[0] == 2.0       # bracketed by 20 and 30
    assert p.process("gas", 31.0)[0] == 0.1       # past the grid: the end value, the flat figure at least
    assert p.process("diesel", 20.0)[0] == 0.1    # no table: the flat figure
    assert p.sigma0("gas", 20.0)[0] == pytest.approx(math.hypot(1.0, 2.0))
    # the cache key changes exactly where the envelope can change: one envelope per cell
    assert p.key("gas", 12.0) == p.key("gas", 17.0) and p.key("gas", 17.0) != p.key("gas", 18.5)
    fresh = lambda load: ProcessNoiseByLoad(["x"], [1.0], {"x": 0.1}, loads=[10.0, 20.0, 30.0],  # noqa: E731
                                            tables={"gas": {"x": [0.5, 2.0, 1.0]}}, load_band=2.0).process("gas", load)[0]
    for a in np.arange(5.0, 36.0, 0.25):
        for b in (a + 0.1, a + 0.2):
            if p.key("gas", a) == p.key("gas", b):
                assert fresh(a) == fresh(b), (a, b)


def test_shipped_table_covers_the_onset_flicker_and_keeps_the_class_noise_elsewhere():
    p = _test().process
    at = lambda mode, load: p.sigma0(mode, load)[MF] / CLASS[MF]  # noqa: E731
    assert at("gas", 23.9) > 1.25      # the measured 0.85 x class in quadrature
    assert at("gas", 60.0) < 1.01      # above the band: the class noise
    assert at("gas", 15.0) < 1.01
    assert at("diesel", 23.9) == pytest.approx(1.0)


def test_bad_table_is_a_one_line_error_naming_the_field():
    bad = {"failure": {"noise": {"process_sigma_by_load": {"load": [10.0, 20.0], "gas": {"brake_power": [1.0]}}}}}

    class C:
        raw, cycle, where = bad, 0.1, "eds.toml"
    with pytest.raises(DataFileError, match=r"process_sigma_by_load.gas\] brake_power"):
        noise_test_from_config(["brake_power"], [17.55], C)
    bad["failure"]["noise"]["process_sigma_by_load"] = {"load": [20.0, 10.0]}
    with pytest.raises(DataFileError, match="load must increase"):
        noise_test_from_config(["brake_power"], [17.55], C)


def _onset_flicker(rng, n, level=3.69, amp=0.042):
    """A healthy gas engine's charge air mass flow at the onset, with its class noise [kg/s].

    The twin's flow there switches between two levels (scavenge flow on or off at a near-zero pressure
    drop; C2028-0032: 3.64 / 3.74 kg/s), a white-noise equivalent of 0.026-0.046 kg/s over 10 s windows:
    here a random telegraph of +-``amp``."""
    return level + amp * np.where(rng.random(n) < 0.5, -1.0, 1.0) + CLASS[MF] * rng.standard_normal(n)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_onset_flicker_is_no_noise_failure_at_its_load(seed):
    rng = np.random.default_rng(seed)
    x = _onset_flicker(rng, 3000)
    plain = NoiseVarianceTest(NAMES, np.hypot(CLASS, 0.0), cycle=0.1)  # the class noise only (before)
    test = _test()
    found_plain = found = False
    row = np.zeros(len(NAMES))
    for k in range(x.size):
        row[:] = np.nan
        row[MF] = x[k]
        test.at("gas", 24.0)
        test.push(row)
        plain.push(row)
        if k % 10 == 9:
            found |= MF in test.excess()
            found_plain |= MF in plain.excess()
    assert found_plain   # the flicker is over the class noise (the false call of C2028-0032)
    assert not found


@pytest.mark.parametrize("load,extra", [(24.0, 0.10), (60.0, 0.06)])
def test_a_noisy_mass_flow_transmitter_is_still_found(load, extra):
    """Excess noise of 2.7 % of the reading at the onset (0.10 kg/s on 3.7) and 0.75 % at 60 % gas (0.06 on 8)."""
    rng = np.random.default_rng(4)
    n = 3000
    x = (_onset_flicker(rng, n) if load < 30 else 8.0 + CLASS[MF] * rng.standard_normal(n)) + extra * rng.standard_normal(n)
    test = _test()
    row = np.full(len(NAMES), np.nan)
    found = False
    for k in range(n):
        row[MF] = x[k]
        test.at("gas", load)
        test.push(row)
        if k % 10 == 9 and MF in test.excess():
            found = True
            break
    assert found
