"""Rotor dynamics of the crankshaft and the turbocharger: ``J omega d(omega)/dt = net power``.

Both are written in rpm: ``dn/dt = P_net / (J omega) * 30 / pi``. A stopped shaft
stays stopped: friction and the load hold it, they never turn it backwards.
"""

from __future__ import annotations

import math

from .xp import NUMPY


def crankshaft_acceleration(speed_state, n_e, brake_power, load_torque, inertia, xp=NUMPY):
    """Engine speed rate under the brake power and the shaft load.

    Parameters
    ----------
    speed_state : array_like
        Engine speed state [rpm] (may be <= 0 for a stopped engine).
    n_e : array_like
        Engine speed used in the rates, the state floored at 1 rpm [rpm].
    brake_power : array_like
        Brake power [W].
    load_torque : array_like
        Shaft load torque [N m].
    inertia : float or array_like
        Moment of inertia of the engine and the driven machine [kg m2].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    array_like
        dn/dt [rpm/s].
    """
    omega = n_e * math.pi / 30.0
    rate = (brake_power - load_torque * omega) / (inertia * omega) * 30.0 / math.pi
    return xp.where(speed_state <= 0.0, xp.maximum(rate, 0.0), rate)


def turbocharger_acceleration(speed_state, n_tc, turbine_power, compressor_power, mechanical_efficiency, inertia,
                              xp=NUMPY):
    """Turbocharger speed rate from the turbine and compressor powers.

    Parameters
    ----------
    speed_state : array_like
        Turbocharger speed state [rpm].
    n_tc : array_like
        Turbocharger speed used in the rates, the state floored at 1 rpm [rpm].
    turbine_power, compressor_power : array_like
        [W].
    mechanical_efficiency : float
        Bearing losses as a share of the turbine power, 1 - loss [-].
    inertia : float or array_like
        Rotor moment of inertia [kg m2].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    array_like
        dn/dt [rpm/s].
    """
    omega = n_tc * math.pi / 30.0
    rate = (mechanical_efficiency * turbine_power - compressor_power) / (inertia * omega) * 30.0 / math.pi
    return xp.where(speed_state <= 0.0, xp.maximum(rate, 0.0), rate)
