"""The engine speed CF against the independent pickups (dftwin.eds.speed_cf_check, issue #8).

Synthetic streams at the control step (20 ms): the shaft, two pickups with the noise of
protection.toml [speed_pickups], and the governor reading with a gain, offset, drift or delay.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dftwin.control.protection_config import load_protection_config
from dftwin.eds.speed_cf_check import SpeedCFCheck, load_speed_cf_config

DT = 0.02
RATED = 514.0


def _check() -> SpeedCFCheck:
    pk = load_protection_config()["speed_pickups"]
    return SpeedCFCheck(load_speed_cf_config(), float(pk["agree_tolerance"]) * RATED)


def _feed(shaft, reading_of, seconds=60.0, seed=0, reading_noise=0.1):
    """Run ``seconds`` of the streams into a fresh check; ``shaft(t)`` [rpm], ``reading_of(t, n_hist)`` [rpm]."""
    pk = load_protection_config()["speed_pickups"]
    rng = np.random.default_rng(seed)
    chk = _check()
    steps = int(round(seconds / DT))
    t = np.arange(steps + 1) * DT
    n = np.array([shaft(x) for x in t])
    for k, tk in enumerate(t):
        r = reading_of(tk, t[: k + 1], n[: k + 1]) + reading_noise * rng.standard_normal()
        b = n[k] + float(pk["backup_noise"]) * rng.standard_normal()
        g = n[k] + float(pk["generator_noise"]) * rng.standard_normal()
        chk.observe(tk, r, b, g, RATED)
    return chk


def _steady(t):
    return RATED + 0.05 * math.sin(2 * math.pi * t / 3.0)


def _delayed(d):
    def rd(t, th, nh):
        return float(np.interp(t - d, th, nh)) if t - d >= 0 else float(nh[0])
    return rd


@pytest.mark.parametrize("gain", [0.90, 0.95, 0.99, 1.01, 1.05, 1.10])
def test_gain_confirmed_at_its_factor(gain):
    chk = _feed(_steady, lambda t, th, nh: gain * nh[-1], seconds=20.0)
    v = chk.judge(1.0 + 1.1 * (1.0 / gain - 1.0), 0.001)  # the DD's estimate, 10 % of the error off
    assert v.what == "confirmed", v.detail
    assert v.ratio == pytest.approx(1.0 / gain, abs=2e-4)


@pytest.mark.parametrize("off", [-0.08, -0.02, 0.02, 0.08])
def test_offset_confirmed_at_the_setpoint_factor(off):
    chk = _feed(_steady, lambda t, th, nh: nh[-1] + off * RATED, seconds=20.0)
    v = chk.judge(1.0 / (1.0 + off), 0.001)
    assert v.what == "confirmed", v.detail
    assert v.ratio == pytest.approx(RATED / (RATED + off * RATED), abs=3e-4)


def test_drift_confirmed():
    rate = 0.0004 * RATED  # 0.04 %/s, additive as the FOS drift
    chk = _feed(_steady, lambda t, th, nh: nh[-1] + rate * max(t - 5.0, 0.0), seconds=40.0)
    a = RATED / (RATED + rate * 35.0)
    v = chk.judge(a, 0.001)
    assert v.what == "confirmed", v.detail


def test_healthy_reading_gets_no_factor():
    chk = _feed(_steady, lambda t, th, nh: nh[-1], seconds=20.0)
    v = chk.judge(1.0105, 0.0004)
    assert v.what == "reads_true", v.detail


def test_factor_of_the_wrong_size_or_sign_is_refused():
    chk = _feed(_steady, lambda t, th, nh: 1.05 * nh[-1], seconds=20.0)
    assert chk.judge(1.02, 0.001).what == "mismatch"
    assert chk.judge(1.03, 0.001).what == "mismatch"
    assert chk.judge(0.97, 0.001).what == "mismatch"


def test_fault_start_restarts_the_window():
    # a gain fault starting 2 s before the judgement: too short a step-free window, no verdict yet
    chk = _feed(_steady, lambda t, th, nh: (1.05 if t >= 18.0 else 1.0) * nh[-1], seconds=20.0)
    assert chk.judge(1 / 1.05, 0.001).what == "wait"


def test_no_vote_no_judgement():
    chk = _check()
    for k in range(1000):
        chk.observe(k * DT, RATED, RATED, RATED * 1.05, RATED)  # the two pickups disagree by 5 %
    assert chk.judge(1.01, 0.001).what == "unknown"


def test_delay_of_a_hunting_shaft_fails_as_delay():
    def shaft(t):
        return RATED + (3.0 * math.sin(2 * math.pi * t / 40.0) if t > 20.0 else 0.0)
    chk = _feed(shaft, _delayed(15.0), seconds=60.0)
    v = chk.judge(1.0105, 0.0004)
    assert v.what == "failed" and v.kind == "delay", v.detail
    assert v.delay == pytest.approx(15.0, abs=1.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(d=st.floats(0.5, 30.0), amp=st.floats(1.0, 15.0), period_factor=st.floats(2.0, 4.0),
       cf=st.floats(0.97, 1.03), seed=st.integers(0, 2**16))
def test_a_delayed_reading_never_gets_a_factor(d, amp, period_factor, cf, seed):
    """Whatever the delay (0.5-30 s) and the governor's limit cycle on it (period 2-4x the delay, the
    hunting a delayed reading makes), the pickups never confirm a CF on the delayed reading."""
    period = period_factor * max(d, 1.0)

    def shaft(t):
        return RATED + (amp * math.sin(2 * math.pi * (t - 10.0) / period) if t > 10.0 else 0.0)
    chk = _feed(shaft, _delayed(d), seconds=70.0, seed=seed)
    if abs(cf - 1.0) < 0.005:
        cf = 1.005
    v = chk.judge(cf, 0.0005)
    assert v.what in ("failed", "reads_true", "mismatch"), v.detail


def test_gain_on_a_noisier_pickup_still_confirmed():
    # 0.5 rpm 1-sigma (5x the campaign's): its own steps are no jump, the window still forms
    chk = _feed(_steady, lambda t, th, nh: 0.95 * nh[-1], seconds=20.0, reading_noise=0.5)
    v = chk.judge(1.0 / 0.95, 0.001)
    assert v.what == "confirmed", v.detail
    assert v.ratio == pytest.approx(1.0 / 0.95, abs=5e-4)


def test_noisy_unbiased_reading_gets_no_factor():
    chk = _feed(_steady, lambda t, th, nh: nh[-1], seconds=30.0, reading_noise=2.0)
    assert chk.judge(1.012, 0.002).what in ("reads_true", "wait")


def test_intermittent_gain_that_ends_reads_true_again():
    # gain -5 % from 0 to 20 s, then the contact is good again: after min_window the reading agrees with the pickups
    chk = _feed(_steady, lambda t, th, nh: (0.95 if t < 20.0 else 1.0) * nh[-1], seconds=30.0)
    assert chk.judge(1.0 / 0.95).what == "reads_true"


def test_offset_told_from_gain_by_an_earlier_shaft_move():
    # the governor holds the reading (shaft + 5 % of rated) at the setpoint: the shaft runs 5 % slow; a load step
    # transient 3-8 s moved it. The factor is the offset's at the setpoint, not the ratio at the slow shaft.
    o = 0.05 * RATED

    def shaft(t):
        return RATED - o + (4.0 * math.sin(math.pi * (t - 3.0) / 5.0) if 3.0 < t < 8.0 else 0.0)
    chk = _feed(shaft, lambda t, th, nh: nh[-1] + o, seconds=30.0)
    v = chk.judge(0.952, 0.001)
    assert v.what == "confirmed", v.detail
    assert v.ratio == pytest.approx(RATED / (RATED + o), abs=3e-4)
    assert abs(v.ratio - (RATED - o) / RATED) > 2e-3
