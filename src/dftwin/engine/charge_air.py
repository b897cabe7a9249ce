"""Air path before the cylinders: air filter, compressor pressure ratio, charge air cooler.

The charge air cooler is an effectiveness-NTU heat exchanger (Incropera & DeWitt,
Fundamentals of Heat and Mass Transfer, sec. 11.4) with the air as the
minimum-capacity stream (``effectiveness = 1 - exp(-NTU)``). Its conductance
falls with the air flow (NTU ~ flow^-n) and with the LT-water flow the
thermostatic valve lets through: a wax element opening proportionally over a
band above its opening temperature holds the charge air temperature.
"""

from __future__ import annotations

from .xp import NUMPY


def compressor_pressure_ratio(p_ir, p_amb, filter_pressure_loss, filter_resistance, cooler_pressure_loss_fraction,
                              cooler_pressure_loss):
    """Compressor inlet pressure and total pressure ratio to deliver the receiver pressure.

    Parameters
    ----------
    p_ir : array_like
        Inlet (charge air) receiver pressure [bar].
    p_amb : float
        Ambient pressure [bar].
    filter_pressure_loss : float
        Pressure loss of the clean air filter and silencer [bar].
    filter_resistance : float or array_like
        Filter loss relative to the clean filter's [-] (1 healthy).
    cooler_pressure_loss_fraction : float
        Charge air cooler air-side pressure loss as a fraction of the receiver pressure [-].
    cooler_pressure_loss : float or array_like
        Cooler pressure loss relative to the clean cooler's [-] (1 healthy).

    Returns
    -------
    p_in : array_like
        Compressor inlet pressure [bar].
    pressure_ratio : array_like
        Compressor outlet / inlet pressure [-].
    """
    p_in = p_amb - filter_pressure_loss * filter_resistance
    return p_in, p_ir * (1.0 + cooler_pressure_loss_fraction * cooler_pressure_loss) / p_in


def charge_air_cooler(m_air, t_in, t_receiver, t_coolant, ntu_factor, design_ntu, ntu_flow_exponent, design_flow,
                      thermostat_opening_temperature, thermostat_band, thermostat_minimum_flow,
                      ntu_coolant_flow_exponent, cp_air, xp=NUMPY):
    """Charge air temperature after the cooler and the heat it removes.

    Parameters
    ----------
    m_air : array_like
        Air mass flow through the cooler (compressor flow) [kg/s].
    t_in : array_like
        Air temperature at the cooler inlet (compressor outlet) [K].
    t_receiver : array_like
        Inlet receiver temperature [K], sensed by the LT-water thermostatic valve.
    t_coolant : array_like
        LT cooling water inlet temperature [K].
    ntu_factor : float or array_like
        Conductance relative to the clean cooler's [-] (1 healthy; fouling < 1).
    design_ntu : float
        Number of transfer units at ``design_flow`` with the valve fully open [-].
    ntu_flow_exponent : float
        Exponent n of NTU ~ (air flow)^-n [-].
    design_flow : float
        Air flow of ``design_ntu`` [kg/s].
    thermostat_opening_temperature : float
        Receiver temperature where the thermostatic valve starts to open [K].
    thermostat_band : float
        Temperature rise over which it opens fully [K].
    thermostat_minimum_flow : float
        Coolant flow share of the closed valve (bypass) [-].
    ntu_coolant_flow_exponent : float
        Exponent of NTU ~ (coolant flow share)^k [-].
    cp_air : float
        Specific heat of air [J/(kg K)].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    t_out : array_like
        Air temperature after the cooler [K].
    heat_flow : array_like
        Heat removed by the cooler [W].
    """
    valve = xp.clip((t_receiver - thermostat_opening_temperature) / thermostat_band, thermostat_minimum_flow, 1.0)
    ntu = design_ntu * ntu_factor * valve**ntu_coolant_flow_exponent * (
        xp.maximum(m_air, 0.05 * design_flow) / design_flow) ** (-ntu_flow_exponent)
    effectiveness = 1.0 - xp.exp(-ntu)
    t_out = t_in - effectiveness * (t_in - t_coolant)
    return t_out, m_air * cp_air * (t_in - t_out)
