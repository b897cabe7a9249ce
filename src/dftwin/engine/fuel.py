"""Fuel admission and heat release per cylinder cycle.

Diesel mode: the fuel rack meters the main injection (fuel per cycle proportional
to the rack). Gas mode: a common-rail pilot of fixed mass per cycle ignites the
gas the gas admission valves (GAVs) admit during their opening time; the GAV flow
follows the ellipse law from the gas manifold into the inlet port.

Part load: the relative wall heat loss, the premixed (constant-volume) share of
the heat release and, in gas mode, the unburnt fuel (methane slip) grow as the
fuel energy per cycle falls, each as a power of the load ratio (the fuel energy
per cycle over its reference at MCR).
"""

from __future__ import annotations

from .gas import ellipse_flow
from .xp import NUMPY


def fuel_admission(rack, gas_duration, p_gm, p_ir, diesel_on, gas_on, rack_fuel_per_percent, pilot_fuel_per_cycle,
                   gav_max_duration, gav_flow_coefficient, t_gas, xp=NUMPY):
    """Fuel admitted per cylinder cycle.

    Parameters
    ----------
    rack : array_like
        Fuel rack actual position [%].
    gas_duration : array_like
        GAV opening time commanded [ms].
    p_gm : array_like
        Gas manifold pressure [bar].
    p_ir : array_like
        Inlet receiver pressure, the GAV back pressure [bar].
    diesel_on, gas_on : bool or array of bool
        Fuel burnt: diesel main injection, or pilot + gas.
    rack_fuel_per_percent : float
        Diesel per cycle and % rack [kg].
    pilot_fuel_per_cycle : float
        Pilot diesel per cycle in gas mode [kg].
    gav_max_duration : float
        Longest GAV opening [ms].
    gav_flow_coefficient : float
        Ellipse-law coefficient of one GAV [kg K^0.5 / (s bar)].
    t_gas : float
        Gas manifold temperature [K].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    diesel : array_like
        Main diesel per cycle [kg].
    pilot : array_like
        Pilot diesel per cycle [kg].
    gas : array_like
        Gas per cycle [kg].
    gav_duration : array_like
        GAV opening time actually applied [ms].
    """
    diesel = xp.where(diesel_on, rack_fuel_per_percent * xp.maximum(rack, 0.0), 0.0)
    pilot = xp.where(gas_on, pilot_fuel_per_cycle, 0.0)
    gav_ms = xp.where(gas_on, xp.clip(gas_duration, 0.0, gav_max_duration), 0.0)
    gav_flow = ellipse_flow(gav_flow_coefficient, p_gm, t_gas, p_ir, xp)  # kg/s while open, per cylinder
    return diesel, pilot, gav_flow * gav_ms * 1e-3, gav_ms


def heat_release(diesel, pilot, gas_fuel, lhv_diesel, lhv_gas, gas, combustion_factor, reference_fuel_energy,
                 combustion_efficiency_diesel, combustion_efficiency_gas, unburnt_load_exponent, max_unburnt_fraction,
                 wall_heat_fraction_diesel, wall_heat_fraction_gas, wall_heat_load_exponent,
                 constant_volume_fraction_diesel, constant_volume_fraction_gas, constant_volume_load_exponent,
                 xp=NUMPY):
    """Fuel energy, heat released, wall heat and constant-volume share per cylinder cycle.

    Parameters
    ----------
    diesel, pilot, gas_fuel : array_like
        Main diesel, pilot diesel and gas per cycle [kg].
    lhv_diesel, lhv_gas : array_like
        Lower heating values [J/kg].
    gas : bool or array of bool
        Gas mode.
    combustion_factor : float or array_like
        Share of the burnt fuel's energy the cylinders release [-] (1 healthy).
    reference_fuel_energy : float
        Fuel energy per cycle of the load ratio 1 [J].
    combustion_efficiency_diesel, combustion_efficiency_gas : float
        Burnt share of the fuel at load ratio 1 [-].
    unburnt_load_exponent : float
        Gas mode unburnt share ~ (load ratio)^-k [-].
    max_unburnt_fraction : float
        Largest unburnt gas share [-].
    wall_heat_fraction_diesel, wall_heat_fraction_gas : float
        Wall heat over heat released at load ratio 1 [-].
    wall_heat_load_exponent : float
        Wall heat fraction ~ (load ratio)^-k [-].
    constant_volume_fraction_diesel, constant_volume_fraction_gas : float
        Premixed share of the heat release at load ratio 1 [-].
    constant_volume_load_exponent : float
        Premixed share ~ (load ratio)^-k [-] (longer ignition delay at low load: Watson,
        Pilley & Marzouk, SAE 800029), at most 0.95.
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    fuel_energy : array_like
        Chemical energy of the fuel per cycle [J].
    released : array_like
        Heat released by combustion [J].
    wall_heat : array_like
        Heat lost to the walls [J].
    constant_volume_fraction : array_like
        Share of the net heat released at constant volume [-].
    """
    q_fuel = (diesel + pilot) * lhv_diesel + gas_fuel * lhv_gas
    load_ratio = xp.maximum(q_fuel, 0.02 * reference_fuel_energy) / reference_fuel_energy
    eta_g = 1.0 - xp.minimum((1.0 - combustion_efficiency_gas) * load_ratio ** (-unburnt_load_exponent),
                             max_unburnt_fraction)
    eta_comb = xp.where(gas, (combustion_efficiency_diesel * pilot * lhv_diesel + eta_g * gas_fuel * lhv_gas)
                        / xp.maximum(q_fuel, 1e-9), combustion_efficiency_diesel)
    q_burn = eta_comb * q_fuel * combustion_factor
    wall = xp.where(gas, wall_heat_fraction_gas, wall_heat_fraction_diesel) * load_ratio ** (-wall_heat_load_exponent)
    cvf = xp.minimum(xp.where(gas, constant_volume_fraction_gas, constant_volume_fraction_diesel)
                     * load_ratio ** (-constant_volume_load_exponent), 0.95)
    return q_fuel, q_burn, wall * q_burn, cvf
