"""Actuator lags: fuel rack, exhaust waste gate and GVU valve as first-order lags.

Each actuator follows its command, clipped to 0-100 %, with a time constant:
``dy/dt = (clip(u, 0, 100) - y) / tau``. The twin integrates these rows exactly
(:class:`dftwin.twin.EngineTwin`), so the step may exceed the time constants.
"""

from __future__ import annotations

from .xp import NUMPY


def actuator_rates(rack, ewg, gvu, rack_command, waste_gate_command, gvu_command, gas, rack_time_constant,
                   waste_gate_time_constant, gvu_time_constant, xp=NUMPY):
    """Rates of the fuel rack, waste gate and GVU valve positions.

    In gas mode the rack is driven to 0 (the pilot comes from the common rail);
    in diesel mode the GVU valve closes.

    Parameters
    ----------
    rack, ewg, gvu : array_like
        Actual positions [%].
    rack_command, waste_gate_command, gvu_command : array_like
        Commands [%].
    gas : bool or array of bool
        Gas mode.
    rack_time_constant, waste_gate_time_constant, gvu_time_constant : float
        [s]
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    tuple of array_like
        d(rack)/dt, d(ewg)/dt, d(gvu)/dt [%/s].
    """
    d_rack = (xp.clip(xp.where(gas, 0.0, rack_command), 0.0, 100.0) - rack) / rack_time_constant
    d_ewg = (xp.clip(waste_gate_command, 0.0, 100.0) - ewg) / waste_gate_time_constant
    d_gvu = (xp.clip(xp.where(gas, gvu_command, 0.0), 0.0, 100.0) - gvu) / gvu_time_constant
    return d_rack, d_ewg, d_gvu
