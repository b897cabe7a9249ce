"""The confirmation of a single-sensor fault while the engine settles after a load change (eds/settling.py)."""

from dataclasses import dataclass

import pytest

from dftwin.eds.settling import SettlingConfirmation, load_settling_confirmation
from dftwin.errors import DataFileError


@dataclass
class _Fit:
    kind: str
    targets: tuple
    theta: tuple
    sigma: tuple


@dataclass
class _Dec:
    detected: bool
    isolated: bool
    best: _Fit | None


def _sensor(name, theta, sigma=0.0002, isolated=True):
    return _Dec(True, isolated, _Fit("sensor", (name,), (theta,), (sigma,)))


def _run(conf, decisions, t0=0.0, period=0.0, dt=0.1):
    """Feed one decision per cycle; the times (from t0) at which the fault was confirmed."""
    got = []
    for k, dec in enumerate(decisions):
        t = round(t0 + dt * k, 10)
        if conf.observe(t, period, dec):
            got.append(t)
    return got


def test_a_constant_bias_is_confirmed_after_the_confirm_time():
    conf = SettlingConfirmation(confirm=5.0, theta_fraction=0.1)
    got = _run(conf, [_sensor("charge_air_pressure", -0.058)] * 80)
    assert got and got[0] == pytest.approx(5.0)


def test_a_decaying_pattern_is_never_confirmed():
    """A settling pattern with the EWG loop's time constant (12 s) changes by 34 % in 5 s."""
    import math

    conf = SettlingConfirmation(confirm=5.0, theta_fraction=0.1)
    decs = [_sensor("charge_air_pressure", -0.03 * math.exp(-0.1 * k / 12.0)) for k in range(300)]
    assert _run(conf, decs) == []


def test_judgements_still_containing_the_sensor_do_not_break_the_chain():
    """C2028-0133: a multiple-fault set with the boost sensor, or its own fit not isolated, for a few cycles."""
    conf = SettlingConfirmation(confirm=5.0, theta_fraction=0.1)
    cap = _sensor("charge_air_pressure", -0.058)
    pair = _Dec(True, False, _Fit("sensors", ("engine_speed", "charge_air_pressure"), (0.013, -0.059), (1e-4, 1e-4)))
    lone = _sensor("charge_air_pressure", -0.060, isolated=False)
    decs = ([cap] * 25 + [pair] * 4 + [lone] * 3) * 3
    got = _run(conf, decs)
    assert got and got[0] >= 5.0 - 1e-9
    assert all(decs[round(t / 0.1)] is cap for t in got)  # only an isolated single-sensor winner confirms


@pytest.mark.parametrize("breaker", [
    _Dec(False, False, None),                                                          # nothing detected
    _Dec(True, True, _Fit("sensor", ("turbocharger_speed",), (0.02,), (1e-4,))),       # another sensor
    _Dec(True, True, _Fit("degradation", ("compressor",), (0.5,), (0.01,))),           # a degradation
    _Dec(True, False, _Fit("sensors", ("engine_speed", "nox"), (0.01, 0.02), (1e-4, 1e-4))),  # a set without it
])
def test_other_evidence_starts_the_chain_again(breaker):
    conf = SettlingConfirmation(confirm=5.0, theta_fraction=0.1)
    cap = _sensor("charge_air_pressure", -0.058)
    got = _run(conf, [cap] * 45 + [breaker] + [cap] * 45)
    assert got == [] or got[0] >= 4.6 + 5.0 - 1e-9


def test_a_new_load_change_starts_the_chain_again():
    conf = SettlingConfirmation(confirm=5.0, theta_fraction=0.1)
    cap = _sensor("charge_air_pressure", -0.058)
    assert _run(conf, [cap] * 45, t0=0.0, period=0.0) == []
    assert _run(conf, [cap] * 10, t0=4.5, period=4.4) == []  # the fits of the earlier period do not count


def test_settings_out_of_range_name_the_field():
    with pytest.raises(DataFileError, match=r"\[settling\].*confirm"):
        load_settling_confirmation({"settling": {"confirm": -1.0}}, "eds.toml")
    with pytest.raises(DataFileError, match="theta_fraction"):
        load_settling_confirmation({"settling": {"theta_fraction": 2.0}}, "eds.toml")
    c = load_settling_confirmation({}, "eds.toml")
    assert (c.confirm, c.theta_fraction) == (5.0, 0.1)
