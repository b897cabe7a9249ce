"""Receivers: the inlet and exhaust receivers and the gas manifold as control volumes.

The inlet and exhaust receivers are filling-and-emptying volumes of an ideal gas
(Watson & Janota, Turbocharging the Internal Combustion Engine, 1982, sec. 9.3):
mass ``dm/dt = m_in - m_out`` and energy ``d(p V / (gamma - 1))/dt = H_in - H_out - Q``
written for pressure and temperature. The gas manifold between the GVU and the
gas admission valves is isothermal.
"""

from __future__ import annotations

from .cylinder import T_REF
from .gas import ellipse_flow
from .xp import NUMPY


def receiver_rates(p, t, volume, gas_constant, cv, net_enthalpy_flow, mass_in, mass_out):
    """Pressure and temperature rates of a filling-and-emptying volume.

    Parameters
    ----------
    p : array_like
        Pressure [bar].
    t : array_like
        Temperature [K].
    volume : float or array_like
        Volume [m3].
    gas_constant, cv : float
        Gas constant and cv of the gas [J/(kg K)].
    net_enthalpy_flow : array_like
        Enthalpy flowing in less enthalpy flowing out and heat lost, each enthalpy
        ``cp T`` on the absolute scale [W].
    mass_in, mass_out : array_like
        Mass flows in and out [kg/s].

    Returns
    -------
    dp_dt : array_like
        [bar/s]
    dt_dt : array_like
        [K/s]
    """
    mass = p * 1e5 * volume / (gas_constant * t)
    dp_pa = gas_constant / (volume * cv) * net_enthalpy_flow
    return dp_pa / 1e5, t * (dp_pa / (p * 1e5) - (mass_in - mass_out) / mass)


def exhaust_receiver_inflow(cylinder_flow, t_cylinder, scavenge_flow, t_ir, t_amb, heat_loss_fraction, cp_air,
                            cp_exhaust, xp=NUMPY):
    """What enters the exhaust receiver: cylinder gas and scavenge air, and the receiver's heat loss.

    Parameters
    ----------
    cylinder_flow, t_cylinder : array_like
        Gas flow out of the cylinders [kg/s] and its temperature [K].
    scavenge_flow : array_like
        Air blown through in the valve overlap [kg/s].
    t_ir : array_like
        Its temperature, the inlet receiver's [K].
    t_amb : array_like
        Ambient temperature [K].
    heat_loss_fraction : float
        Heat lost by the receiver and manifold over the inflow's sensible enthalpy above
        ambient [-].
    cp_air, cp_exhaust : float
        Specific heats [J/(kg K)].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    enthalpy_in : array_like
        Sensible enthalpy flow in, referenced to :data:`~dftwin.engine.cylinder.T_REF` [W].
    mass_in : array_like
        Mass flow in [kg/s].
    heat_loss : array_like
        Heat lost to the surroundings [W].
    """
    h_in = cylinder_flow * cp_exhaust * (t_cylinder - T_REF) + scavenge_flow * cp_air * (t_ir - T_REF)
    m_in = cylinder_flow + scavenge_flow
    t_in_mix = T_REF + h_in / (xp.maximum(m_in, 1e-9) * cp_exhaust)
    return h_in, m_in, heat_loss_fraction * m_in * cp_exhaust * (t_in_mix - t_amb)


def gas_manifold(p_gm, gvu_position, p_supply, gas_flow, leak, gas, gvu_flow_coefficient, t_gas, gas_constant, volume,
                 vent_pressure, vent_time_constant, xp=NUMPY):
    """GVU flow into the gas manifold and the manifold pressure rate (isothermal).

    Gas mode: the GVU valve feeds the manifold, the GAVs and a leak (if any) empty it.
    Diesel mode: the manifold is vented towards ``vent_pressure`` (first-order).

    Parameters
    ----------
    p_gm : array_like
        Gas manifold pressure [bar].
    gvu_position : array_like
        GVU valve actual position [% open].
    p_supply : array_like
        Gas pressure before the GVU valve [bar].
    gas_flow : array_like
        Gas the GAVs admit to the cylinders [kg/s].
    leak : array_like
        Gas leaking out of the manifold [kg/s].
    gas : bool or array of bool
        Gas mode.
    gvu_flow_coefficient : float
        Ellipse-law coefficient of the fully open GVU valve [kg K^0.5 / (s bar)].
    t_gas : float
        Manifold temperature [K].
    gas_constant : float
        Gas constant of the fuel gas [J/(kg K)].
    volume : float
        Manifold volume [m3].
    vent_pressure, vent_time_constant : float
        Vented manifold pressure [bar] and the venting time constant [s].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    gvu_flow : array_like
        Gas through the GVU valve [kg/s].
    dp_dt : array_like
        Manifold pressure rate [bar/s].
    """
    gvu_flow = ellipse_flow(gvu_flow_coefficient * xp.clip(gvu_position, 0.0, 100.0) / 100.0, p_supply, t_gas, p_gm, xp)
    dp_gas = gas_constant * t_gas / (volume * 1e5) * (gvu_flow - gas_flow - leak)
    return gvu_flow, xp.where(gas, dp_gas, (vent_pressure - p_gm) / vent_time_constant)
