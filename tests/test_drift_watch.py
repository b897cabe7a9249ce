"""DriftWatch: the line through a corrected sensor's error estimates and the drift decisions on it."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dftwin.eds.drift_watch import DriftObservation, DriftWatch, fit_line


@given(a=st.floats(-0.05, 0.05), r=st.floats(-0.002, 0.002), n=st.integers(2, 6), t0=st.floats(0.0, 500.0))
def test_line_through_exact_estimates_is_exact(a, r, n, t0):
    obs = [DriftObservation(t0 + 10.0 * k, a + r * 10.0 * k, 0.001, 1, 75.0) for k in range(n)]
    f = fit_line(obs)
    assert f.rate == pytest.approx(r, abs=1e-12)
    assert f.error_at(t0) == pytest.approx(a, abs=1e-12)
    assert f.span == pytest.approx(10.0 * (n - 1))
    # the rate's 1-sigma: sigma / sqrt(sum (t - t_mean)^2)
    tm = t0 + 5.0 * (n - 1)
    assert f.rate_sigma == pytest.approx(0.001 / math.sqrt(sum((t0 + 10.0 * k - tm) ** 2 for k in range(n))))


def test_single_estimate_has_no_rate():
    f = fit_line([DriftObservation(1.0, 0.01, 0.001, 1, 50.0)])
    assert f.rate == 0.0 and math.isnan(f.rate_sigma)
    assert fit_line([]) is None


@given(sign=st.sampled_from([-1.0, 1.0]), grow=st.floats(0.0, 0.03))
def test_growth_counts_only_at_the_same_level_and_beyond_z_sigma(sign, grow):
    w = DriftWatch(z=3.0, load_tolerance=1.0)
    w.observe("s", 10.0, sign * 0.012, 0.001, 1, 75.0)
    e = sign * (0.012 + grow)
    significant = grow >= 3.0 * math.hypot(0.001, 0.001)
    assert (w.grows("s", 40.0, e, 0.001, 1, 75.5) is not None) == significant
    assert w.grows("s", 40.0, e, 0.001, 1, 60.0) is None   # another load: an offset's relative size changes there
    assert w.grows("s", 40.0, e, 0.001, 2, 75.0) is None   # another mode
    assert w.grows("s", 40.0, -e, 0.001, 1, 75.0) is None  # the other way: not a growth


def test_line_followed_no_further_than_its_evidence():
    w = DriftWatch()
    w.observe("s", 10.0, 0.01, 0.001, 1, 75.0)
    w.observe("s", 30.0, 0.02, 0.001, 1, 75.0)
    w.recognise("s", 30.0)
    assert w.compensation("s", 40.0) == pytest.approx(0.025)
    assert w.compensation("s", 50.0) == pytest.approx(0.03)       # span 20 s after the last estimate
    assert w.compensation("s", 50.5) is None and w.track("s").state == "held"
    w.confirm(60.0)                                                 # a steady judgement found it in band
    assert w.compensation("s", 70.0) == pytest.approx(0.04)
    assert w.track("s").state == "tracking"


def test_short_of_line_ends_the_tracking():
    w = DriftWatch()
    w.observe("s", 10.0, 0.01, 0.001, 1, 75.0)
    w.observe("s", 30.0, 0.02, 0.001, 1, 75.0)
    w.recognise("s", 30.0)
    assert not w.short_of_line("s", 50.0, 0.03, 0.001)
    assert w.short_of_line("s", 50.0, 0.02, 0.001)   # stopped at 2 %: 1 % short of the line
    w.observe("s", 50.0, 0.02, 0.001, 1, 75.0)
    w.stop("s")
    assert w.track("s").state == "stopped" and len(w.track("s").observations) == 1
    assert w.compensation("s", 60.0) is None
    assert w.drifting("s")  # once recognised, one alarm per cause
