"""NOx and CO2 correlations.

NOx: thermal (extended Zeldovich) NO formation rate ~ exp(-Ta / T_flame),
Ta = 38 370 K (Heywood 1988, eq. 11.8). Diesel: a diffusion flame burns at a
near-stoichiometric local mixture, so T_flame is the stoichiometric adiabatic
flame temperature reached from the compression temperature; lambda matters
little. Gas: lean premixed combustion, so T_flame is the adiabatic flame
temperature of the whole charge at its lambda, which gives the strong lambda
dependence of lean-burn gas engines (NOx roughly halves per +0.1 in lambda near
lambda 2). The scale coefficient of each mode is tuned to the IMO tier the mode
must meet (engine data file, ``[cylinder.*].nox_coefficient``).

CO2: from the fuel carbon, per kg of fuel (IMO MEPC.308(73) conversion factors).
"""

from __future__ import annotations

from .xp import NUMPY


def flame_temperature(t_start, lhv, air_fuel_ratio, cp_products):
    """Adiabatic flame temperature [K] of a charge at ``air_fuel_ratio``.

    Parameters
    ----------
    t_start : array_like
        Temperature before combustion [K] (end of compression).
    lhv : array_like
        Fuel lower heating value [J/kg].
    air_fuel_ratio : array_like
        Air / fuel mass ratio of the burning mixture [-].
    cp_products : float
        Mean cp of the products over the temperature rise [J/(kg K)]
        (includes a dissociation allowance).
    """
    return t_start + lhv / (cp_products * (1.0 + air_fuel_ratio))


def thermal_nox(coefficient, t_flame, activation_temperature, xp=NUMPY):
    """Brake-specific NOx [g/kWh] = coefficient * exp(-Ta / T_flame)."""
    return coefficient * xp.exp(-activation_temperature / t_flame)


def engine_nox(t_compression_end, trapped_lambda, pilot_flow, fuel_power, bsec, gas, lhv_diesel, lhv_gas,
               afr_diesel, afr_gas, coefficient_diesel, coefficient_gas, cp_products_diesel, cp_products_gas,
               activation_temperature, xp=NUMPY):
    """Brake-specific NOx of the engine [g/kWh].

    Diesel mode: the main injection burns as a near-stoichiometric diffusion flame.
    Gas mode: the lean premixed charge burns at the flame temperature of the trapped
    mixture, and the pilot diesel adds its own thermal NO as a near-stoichiometric
    diffusion flame, in proportion to its energy share (dominant at low load, where the
    share is high). The correlation is per unit of fuel energy at the reference BSEC
    (7 300 kJ/kWh): the emission scales with the BSEC, at most five-fold.

    Parameters
    ----------
    t_compression_end : array_like
        Temperature at the end of compression [K].
    trapped_lambda : array_like
        Trapped air over stoichiometric air [-].
    pilot_flow : array_like
        Pilot diesel flow [kg/s].
    fuel_power : array_like
        Fuel power, all fuels [kW].
    bsec : array_like
        Brake-specific energy consumption [kJ/kWh].
    gas : bool or array of bool
        Gas mode.
    lhv_diesel, lhv_gas : array_like
        Lower heating values [J/kg].
    afr_diesel, afr_gas : float
        Stoichiometric air / fuel ratios [-].
    coefficient_diesel, coefficient_gas : float
        Scale coefficients of :func:`thermal_nox` per mode [g/kWh].
    cp_products_diesel, cp_products_gas : float
        Mean cp of the products per mode [J/(kg K)].
    activation_temperature : float
        Zeldovich activation temperature [K].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    array_like
        NOx [g/kWh].
    """
    afr_flame = xp.where(gas, afr_gas * trapped_lambda, afr_diesel)
    lhv_flame = xp.where(gas, lhv_gas, lhv_diesel)
    cp_flame = xp.where(gas, cp_products_gas, cp_products_diesel)
    t_flame = flame_temperature(t_compression_end, lhv_flame, afr_flame, cp_flame)
    nox_main = thermal_nox(xp.where(gas, coefficient_gas, coefficient_diesel), t_flame, activation_temperature, xp)
    t_pilot = flame_temperature(t_compression_end, lhv_diesel, afr_diesel, cp_products_diesel)
    pilot_share = pilot_flow * lhv_diesel / xp.maximum(fuel_power * 1e3, 1e-6)
    nox_pilot = pilot_share * thermal_nox(coefficient_diesel, t_pilot, activation_temperature, xp)
    return (nox_main + xp.where(gas, nox_pilot, 0.0)) * xp.minimum(bsec / 7300.0, 5.0)


def co2_flow(diesel_flow, gas_flow, gas_lhv, co2_per_kg_diesel, co2_per_kg_gas_at_50mj):
    """CO2 mass flow from the fuel carbon [kg/s].

    Parameters
    ----------
    diesel_flow : array_like
        Diesel flow, main and pilot [kg/s].
    gas_flow : array_like
        Gas flow [kg/s].
    gas_lhv : array_like
        Gas lower heating value [MJ/kg]: the gas conversion factor scales with it (more
        carbon per kg in a richer gas).
    co2_per_kg_diesel : float
        [kg CO2 / kg diesel].
    co2_per_kg_gas_at_50mj : float
        [kg CO2 / kg gas] at 50 MJ/kg.

    Returns
    -------
    array_like
        [kg/s]
    """
    return co2_per_kg_diesel * diesel_flow + co2_per_kg_gas_at_50mj * gas_lhv / 50.0 * gas_flow
