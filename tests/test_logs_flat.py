"""On averaged logs a factor is never proposed from samples that did not change at all (possibly frozen)."""

from __future__ import annotations

import types

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dftwin.logs.diagnose import flat_over


def _raw(values, dt=60.0, t0=1.0e9):
    v = np.asarray(values, float)
    cs = types.SimpleNamespace(time=t0 + dt * np.arange(v.size), value=v)
    return types.SimpleNamespace(channels={"charge_air_pressure": cs}), t0


def test_equal_averages_over_the_window_are_flat():
    raw, t0 = _raw([3.10, 3.12, 3.2, 3.2, 3.2, 3.2, 3.2])
    assert flat_over(raw, "charge_air_pressure", 6 * 60.0, 240.0, t0)
    # the window reaching back to a sample that differs: not flat
    assert not flat_over(raw, "charge_air_pressure", 6 * 60.0, 300.0, t0)


def test_too_few_samples_or_another_channel_say_nothing():
    raw, t0 = _raw([3.2, 3.2])
    assert not flat_over(raw, "charge_air_pressure", 60.0, 240.0, t0)
    assert not flat_over(raw, "engine_speed", 60.0, 240.0, t0)


@settings(max_examples=50, deadline=None)
@given(st.floats(2.0, 4.0), st.floats(1e-4, 0.05), st.integers(0, 4))
def test_one_changed_sample_in_the_window_is_not_flat(level, step, where):
    """Adversarial: a live reading that moved by one resolution step anywhere in the window keeps its factor."""
    v = np.full(5, level)
    v[where] += step
    raw, t0 = _raw(v)
    assert not flat_over(raw, "charge_air_pressure", 4 * 60.0, 240.0, t0)


def test_nan_samples_are_not_variation():
    raw, t0 = _raw([3.2, np.nan, 3.2, 3.2, np.nan, 3.2])
    assert flat_over(raw, "charge_air_pressure", 5 * 60.0, 300.0, t0)
