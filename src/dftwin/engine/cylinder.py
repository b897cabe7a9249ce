"""Cylinder closed cycle (Seiliger / dual cycle) and friction.

The Seiliger cycle (Seiliger 1922; Heywood, Internal Combustion Engine
Fundamentals, 1988, sec. 5.3 "dual cycle") approximates the high-pressure part of a
real cycle by polytropic compression, heat release partly at constant volume
and partly at constant pressure, and polytropic expansion. It gives the
indicated work and the maximum cylinder pressure; the exhaust temperature
follows from the first law of the cylinder as an open system over a cycle (see
``plant.py``), so that energy is conserved exactly.

Friction: the Chen-Flynn form FMEP = a + b p_max + c c_m (Chen & Flynn, SAE
650733, 1965) with coefficients for a large medium-speed engine.

Gas exchange: the trapped charge fills the swept volume at the receiver state
times a volumetric efficiency; the valve overlap scavenges air straight through
to the exhaust receiver (ellipse law between the receivers).
"""

from __future__ import annotations

from .gas import ellipse_flow
from .xp import NUMPY

#: Reference temperature of the sensible enthalpies, the LHV reference state [K].
T_REF = 298.15


def gas_exchange(n_e, p_ir, t_ir, p_er, cylinders, cycles_per_rev, volumetric_efficiency, swept_volume_cylinder,
                 gas_constant, scavenge_flow_coefficient, xp=NUMPY):
    """Cylinder cycle rate, trapped air and scavenge air.

    Parameters
    ----------
    n_e : array_like
        Engine speed [rpm].
    p_ir, t_ir : array_like
        Inlet receiver pressure [bar] and temperature [K].
    p_er : array_like
        Exhaust receiver pressure [bar].
    cylinders : int
        Number of cylinders [-].
    cycles_per_rev : float
        Working cycles per cylinder and revolution [-] (0.5 for a four-stroke).
    volumetric_efficiency : float
        Trapped charge over the swept volume at the receiver state [-].
    swept_volume_cylinder : float
        Swept volume of one cylinder [m3].
    gas_constant : float
        Gas constant of air [J/(kg K)].
    scavenge_flow_coefficient : float
        Ellipse-law coefficient of the valve overlap [kg K^0.5 / (s bar)].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    cycle_rate : array_like
        Cylinder cycles per second, all cylinders [1/s].
    trapped_per_cycle : array_like
        Air trapped per cylinder cycle [kg].
    trapped_flow : array_like
        Trapped air flow, all cylinders [kg/s].
    scavenge_flow : array_like
        Air blown through to the exhaust receiver [kg/s].
    """
    cycle_rate = cylinders * n_e / 60.0 * cycles_per_rev
    trapped = volumetric_efficiency * p_ir * 1e5 * swept_volume_cylinder / (gas_constant * t_ir)
    return cycle_rate, trapped, trapped * cycle_rate, ellipse_flow(scavenge_flow_coefficient, p_ir, t_ir, p_er, xp)


def seiliger_cycle(p1, t1, m, q, cv_fraction, *, r_c, r_e, n_c, n_e, cv, gas_constant, v_tdc, xp=NUMPY):
    """Closed-cycle work and peak conditions per cylinder and cycle.

    Parameters
    ----------
    p1 : array_like
        Pressure at inlet valve closure [Pa].
    t1 : array_like
        Temperature at inlet valve closure [K].
    m : array_like
        Trapped charge mass [kg].
    q : array_like
        Heat released to the working gas [J].
    cv_fraction : array_like
        Share of ``q`` released at constant volume [-].
    r_c : float
        Effective compression ratio [-]: volume at inlet valve closure over
        clearance volume (Miller timing makes it smaller than the geometric one).
    r_e : float
        Expansion ratio [-]: volume at exhaust valve opening over clearance
        volume (close to the geometric compression ratio). r_e > r_c is the
        Miller cycle's extra expansion.
    n_c, n_e : float
        Polytropic exponents of compression and expansion [-].
    cv, gas_constant : float
        Working-gas cv and gas constant [J/(kg K)].
    v_tdc : float
        Clearance volume [m3].

    Returns
    -------
    work [J], p_max [Pa], t_max [K], t_compression_end [K]
    """
    m = xp.maximum(m, 1e-6)
    t2 = t1 * r_c ** (n_c - 1.0)
    p2 = p1 * r_c**n_c
    t3 = t2 + cv_fraction * q / (m * cv)
    p3 = p2 * t3 / t2
    cp = cv + gas_constant
    t4 = t3 + (1.0 - cv_fraction) * q / (m * cp)
    v2 = v_tdc
    v_evo = v_tdc * r_e
    v4 = xp.minimum(v2 * t4 / t3, v_evo)
    t5 = t4 * (v4 / v_evo) ** (n_e - 1.0)
    w_comp = m * gas_constant * (t2 - t1) / (n_c - 1.0)
    w_cp = m * gas_constant * (t4 - t3)
    w_exp = m * gas_constant * (t4 - t5) / (n_e - 1.0)
    return w_cp + w_exp - w_comp, p3, t4, t2


def friction_mep(p_max_bar, piston_speed, *, a, b, c):
    """Friction mean effective pressure [bar] (Chen-Flynn).

    Parameters
    ----------
    p_max_bar : array_like
        Maximum cylinder pressure [bar].
    piston_speed : array_like
        Mean piston speed [m/s].
    a, b, c : float
        Constant [bar], peak-pressure [bar/bar] and piston-speed [bar/(m/s)] terms.
    """
    return a + b * p_max_bar + c * piston_speed


def closed_cycle(p_ir, t_charge, trapped_air, fuel, net_heat, cv_fraction, trapped_charge, r_c, r_e, n_c, n_e, cv,
                 gas_constant, v_tdc, xp=NUMPY):
    """Work, peak pressure and end-of-compression temperature of a cycle with exhaust valve leakage.

    Part of the charge escapes to the exhaust receiver during compression and combustion
    (``trapped_charge`` < 1): less charge is compressed (lower peak pressure) and the escaping
    share does no work on the piston; it still leaves the cylinder with its enthalpy (the
    first law of :func:`cylinder_exit_temperature` puts the lost work into the exhaust).

    Parameters
    ----------
    p_ir : array_like
        Inlet receiver pressure [bar].
    t_charge : array_like
        Charge temperature at inlet valve closure [K].
    trapped_air, fuel : array_like
        Air trapped and fuel admitted per cylinder cycle [kg].
    net_heat : array_like
        Heat released less wall heat per cycle [J].
    cv_fraction : array_like
        Share of ``net_heat`` released at constant volume [-].
    trapped_charge : float or array_like
        Share of the charge that stays trapped [-] (1 healthy).
    r_c, r_e, n_c, n_e, cv, gas_constant, v_tdc
        As :func:`seiliger_cycle`.
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    work : array_like
        Closed-cycle work per cylinder cycle [J].
    p_max : array_like
        Maximum cylinder pressure [bar].
    t_compression_end : array_like
        Temperature at the end of compression [K].
    """
    w_cyc, p_max_pa, _t_max, t2 = seiliger_cycle(
        p_ir * 1e5 * trapped_charge, t_charge, trapped_air * trapped_charge + fuel, net_heat, cv_fraction,
        r_c=r_c, r_e=r_e, n_c=n_c, n_e=n_e, cv=cv, gas_constant=gas_constant, v_tdc=v_tdc, xp=xp,
    )
    return w_cyc * trapped_charge, p_max_pa / 1e5, t2


def shaft_power(work, p_ir, p_er, p_max, n_e, cycle_rate, fuel_on, swept_volume_cylinder, swept_volume, stroke,
                cycles_per_rev, fmep_constant, fmep_per_pmax, fmep_per_piston_speed, xp=NUMPY):
    """Indicated (closed cycle + pumping), friction and brake power of the engine.

    Parameters
    ----------
    work : array_like
        Closed-cycle work per cylinder cycle [J].
    p_ir, p_er : array_like
        Inlet and exhaust receiver pressures [bar] (the pumping loop).
    p_max : array_like
        Maximum cylinder pressure [bar].
    n_e : array_like
        Engine speed [rpm].
    cycle_rate : array_like
        Cylinder cycles per second, all cylinders [1/s].
    fuel_on : bool or array of bool
        False after a shutdown: the engine is dragged by its friction only.
    swept_volume_cylinder, swept_volume : float
        Swept volume of one cylinder and of the engine [m3].
    stroke : float
        Piston stroke [m].
    cycles_per_rev : float
        Working cycles per cylinder and revolution [-].
    fmep_constant, fmep_per_pmax, fmep_per_piston_speed : float
        Chen-Flynn coefficients (:func:`friction_mep`) [bar], [bar/bar], [bar/(m/s)].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    indicated : array_like
        Indicated power [W].
    friction : array_like
        Friction power [W].
    brake : array_like
        Brake power [W].
    """
    w_pump_cyc = (p_ir - p_er) * 1e5 * swept_volume_cylinder
    p_ind = (work + w_pump_cyc) * cycle_rate
    piston_speed = 2.0 * stroke * n_e / 60.0
    fmep = friction_mep(p_max, piston_speed, a=fmep_constant, b=fmep_per_pmax, c=fmep_per_piston_speed)
    p_fric = fmep * 1e5 * swept_volume * n_e / 60.0 * cycles_per_rev
    return p_ind, p_fric, xp.where(fuel_on, p_ind - p_fric, -p_fric)


def cylinder_exit_temperature(trapped_flow, diesel_flow, pilot_flow, gas_flow, t_ir, t_charge, net_heat_flow, indicated_power, cp_air,
                              cp_exhaust, t_wall_warm, xp=NUMPY):
    """Gas leaving the cylinders: open-system first law over a cycle, with the warm-wall floor.

    Sensible enthalpies are referenced to :data:`T_REF`, the reference state of the fuels' LHV.

    Hot walls: with little or no fuel (a fuel cut, a step to no load, a shutdown) the cycle is
    an expander driven by the boost the turbocharger still delivers (positive pumping work) and
    would send the gas out colder than it came in, below ambient (and the turbine would expand
    it further). The liner, head and piston of a warm engine are never colder than the HT
    jacket water around them and heat such a charge: the gas leaves no colder than the warm
    walls (``engine_thermal.toml``) nor than the charge at inlet valve closure. The heat the
    walls give back is taken off the wall heat loss. Fired cycles (>= 10 % load) leave at
    500-800 K: the floor never acts there.

    Parameters
    ----------
    trapped_flow : array_like
        Trapped air flow [kg/s].
    diesel_flow, pilot_flow, gas_flow : array_like
        Main diesel, pilot diesel and gas flows [kg/s].
    t_ir : array_like
        Inlet receiver temperature [K].
    t_charge : array_like
        Charge temperature at inlet valve closure [K].
    net_heat_flow : array_like
        Heat released less wall heat, all cylinders [W].
    indicated_power : array_like
        Indicated power [W].
    cp_air, cp_exhaust : float
        Specific heats of air and exhaust gas [J/(kg K)].
    t_wall_warm : float
        Temperature of the warm cylinder walls [K].
    xp : namespace
        :data:`~dftwin.engine.xp.NUMPY` or :data:`~dftwin.engine.xp.SCALAR`.

    Returns
    -------
    mass_flow : array_like
        Gas flow out of the cylinders [kg/s].
    temperature : array_like
        Its temperature [K].
    heat_from_walls : array_like
        Heat the warm walls give to an unfired charge [W] (0 when fired).
    """
    m_out = trapped_flow + diesel_flow + pilot_flow + gas_flow
    h_out = trapped_flow * cp_air * (t_ir - T_REF) + net_heat_flow - indicated_power
    t_floor = xp.maximum(t_charge, t_wall_warm)
    q_from_walls = xp.maximum(m_out * cp_exhaust * (t_floor - T_REF) - h_out, 0.0)
    h_out = h_out + q_from_walls
    return m_out, T_REF + h_out / (xp.maximum(m_out, 1e-9) * cp_exhaust), q_from_walls
