"""Healthy actuators stay quiet through fuel moves the ECS itself commands (control/actuator_watch.py).

* The fuel actuators' lag check compares the position with the actuator's *expected* response (the
  command clipped to the stroke, through its own lag): a healthy rack cut to 0 and ramped back within
  its 0.05 s lag is no "lag" (campaign seed 2028 C2028-0504), a delayed or held rack still is.
* While the ECS commands a known move (speed source substituted, limiter load share, mode transfer)
  and ``commanded_move_hold`` after, the lag check and the hunting blame hold (adversarial PF8-08).
* The boost is judged against the turbocharger-speed relation through such a transient.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dftwin.control.actuator_watch import ActuatorWatch
from dftwin.control.protection_config import load_protection_config

DT = 0.02
TAU = 0.05  # s, engine_9l50df.toml rack_time_constant
PROT = load_protection_config()
CFG = PROT["actuator_watch"]


def _rack(cmd, delay_s=0.0, hold_from=None):
    """Rack position: the clipped command through the first-order lag, delayed by ``delay_s``, held from an index."""
    a = 1.0 - math.exp(-DT / TAU)
    k = int(round(delay_s / DT))
    x, out = float(cmd[0]), []
    for i in range(cmd.size):
        if hold_from is not None and i >= hold_from:
            out.append(x)
            continue
        u = min(max(cmd[max(i - k, 0)], 0.0), 100.0)
        x += (u - x) * a
        out.append(x)
    return np.array(out)


def _cut_and_ramp(n=2500):
    """The governor's answer to a +33 % speed reading, then to the substitute: 72 % -> cut to (below) 0 for 1.4 s,
    ramp back at 110 %/s, then a hunting-sized oscillation (C2028-0504 and a rack delay's limit cycle)."""
    t = np.arange(n) * DT
    cmd = np.full(n, 72.0)
    cmd[(t >= 18.6) & (t < 20.0)] = -15.0                      # below the stroke: the position stops at 0
    ramp = (t >= 20.0) & (t < 20.5)
    cmd[ramp] = 110.0 * (t[ramp] - 20.0)
    cmd[t >= 20.5] = 54.0 + 8.0 * np.sin(2 * np.pi * (t[t >= 20.5] - 20.5) / 3.0)
    return t, cmd


def _lagging(w, cmd, pos, t):
    for i in range(cmd.size):
        if w.update_lag({"fuel_rack": (float(cmd[i]), float(pos[i]))}, float(t[i])):
            return float(t[i])
    return None


def test_a_healthy_rack_through_a_cut_and_ramp_is_no_lag():
    t, cmd = _cut_and_ramp()
    w = ActuatorWatch(CFG, DT, time_constants={"fuel_rack": TAU})
    assert _lagging(w, cmd, _rack(cmd), t) is None


@pytest.mark.parametrize("delay", [0.5, 1.0])
def test_a_delayed_rack_is_still_lagging(delay):
    t, cmd = _cut_and_ramp()
    w = ActuatorWatch(CFG, DT, time_constants={"fuel_rack": TAU})
    got = _lagging(w, cmd, _rack(cmd, delay_s=delay), t)
    assert got is not None and got > 20.0


def test_a_held_rack_is_still_lagging():
    t, cmd = _cut_and_ramp()
    w = ActuatorWatch(CFG, DT, time_constants={"fuel_rack": TAU})
    assert _lagging(w, cmd, _rack(cmd, hold_from=int(21.0 / DT)), t) is not None


def test_commanded_moves_hold_the_lag_check_for_the_hold_time():
    t, cmd = _cut_and_ramp()
    w = ActuatorWatch(CFG, DT, time_constants={"fuel_rack": TAU})
    hold = w.commanded_move_hold
    assert hold >= float(PROT["hunting"]["window"])  # reversals of the move leave the limit-cycle window
    w.note_ecs_state(0.0, speed_substituted=False, limiter_share=False, gas_mode=False)
    w.note_ecs_state(18.66, speed_substituted=True, limiter_share=False, gas_mode=False)
    assert w.commanded_move(18.7) and w.commanded_move(18.66 + hold - 0.01) and not w.commanded_move(18.66 + hold)
    assert "speed source" in w.commanded_move_why
    got = _lagging(w, cmd, _rack(cmd, delay_s=1.0), t)
    assert got is not None and got >= 18.66 + hold  # judged again after the hold: a real lag is found
    # the limiter share holds while it lasts; a mode transfer is an edge
    w2 = ActuatorWatch(CFG, DT, time_constants={"fuel_rack": TAU})
    w2.note_ecs_state(0.0, speed_substituted=False, limiter_share=False, gas_mode=True)
    assert not w2.commanded_move(1.0)
    w2.note_ecs_state(25.5, speed_substituted=False, limiter_share=False, gas_mode=False)
    assert w2.commanded_move(25.6) and "mode" in w2.commanded_move_why
    for k in range(100):
        w2.note_ecs_state(28.0 + k, speed_substituted=False, limiter_share=True, gas_mode=False)
    assert w2.commanded_move(127.0 + hold - 0.1) and not w2.commanded_move(127.0 + hold + 0.1)


def test_boost_through_a_commanded_transient_is_judged_on_the_turbocharger_speed():
    """C2028-0504 in numbers: healthy boost 4.196 bar at 15 784 rpm; after the rack cut 2.26 bar at 9 330 rpm."""
    from dftwin.control.sensor_supervisor import ControlSensorSupervisor

    sup = ControlSensorSupervisor(DT, 1, lambda load: 2.0, PROT)
    sup._boost_c = (4.196 - sup._p0) / 15784.0**2
    assert sup._transient_boost(False, 9330.0, 4.196) is None            # no transient: the expected boost
    got = sup._transient_boost(True, 9330.0, 4.196)
    assert got == pytest.approx(2.117, abs=0.01) and abs(2.26 / got - 1.0) < 0.30
    assert sup._transient_boost(False, 12000.0, 4.196) is not None       # not recovered yet: still the relation
    assert sup._transient_boost(False, 15700.0, 4.196) is None           # recovered: back to the expected boost
    sup._boost_c = None
    assert math.isnan(sup._transient_boost(True, 9330.0, 4.196))         # no relation learned: not judged


def test_best_lag_of_a_position_equal_to_its_expected_response_is_no_lag():
    """The EWG position of a healthy run (campaign seed 2028 C2028-0509, 32 s of 44.358 % flat to 1e-6 %,
    then a 4.5 % move) equals its expected response to the last bit: roundoff of the uncentred sums of
    squares gave a negative residual, ratio -6.8e10, and "waste gate valve 11.6 s behind its command"."""
    from pathlib import Path

    from dftwin.control.actuator_watch import best_lag

    x = np.load(Path(__file__).parent / "data" / "ewg_position_c2028_0509.npz")["position"]
    k, ratio = best_lag(x, x.copy(), 600)
    assert (k, ratio) == (0, 1.0)
    # delayed by 1 s it is found, with the delay
    k, ratio = best_lag(x[:-50], x[50:], 600)
    assert k == 50 and ratio < 0.5


def _boost_follow(reading, expected, seed=0):
    """Feed the ECS boost check at 50 Hz with 0.012 bar noise on the reading; the failure kind or None."""
    from dftwin.control.sensor_validation import ControlSensorCheck
    from dftwin.signals import SIGNALS

    chk = ControlSensorCheck("charge_air_pressure", PROT["boost_validation"], SIGNALS["charge_air_pressure"].range, DT)
    rng = np.random.default_rng(seed)
    for i, (x, e) in enumerate(zip(reading, expected)):
        kind = chk.update(i * DT, float(x + 0.012 * rng.standard_normal()), float(e), float(e), True)
        if kind:
            return kind
    return None


def _down_and_up():
    """Diesel 40 -> 26.5 % (10 s ramp) and after 18 s back up to 35 % (8.5 s): C2028-0054's boost in shape [bar]."""
    t = np.arange(int(90.0 / DT)) * DT
    exp = np.interp(t, [0.0, 10.0, 20.0, 38.0, 46.5, 90.0], [2.0, 2.0, 1.547, 1.547, 1.830, 1.830])
    true = np.empty_like(exp)
    true[0] = 2.17
    a = 1.0 - math.exp(-DT / 4.0)  # the turbocharger's lag behind the expected value
    for i in range(1, t.size):
        true[i] = true[i - 1] + (exp[i] - true[i - 1]) * a
    return t, exp, true


def test_a_boost_reading_that_went_down_and_up_with_the_engine_is_not_frozen():
    t, exp, true = _down_and_up()
    assert _boost_follow(true, exp) is None


def test_a_boost_reading_frozen_with_noise_on_top_is_still_frozen():
    t, exp, true = _down_and_up()
    frozen = np.where(t < 30.0, true, true[int(30.0 / DT)])  # stuck at the bottom, the engine goes back up
    assert _boost_follow(frozen, exp) == "frozen"
