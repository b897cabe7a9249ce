"""The mean-value engine plant: receivers, turbocharger, cylinders, crankshaft.

All arrays carry a leading batch axis (one entry per engine), so one call
advances many engines at once: a single engine in a scenario, 1 280 DoE points,
or a fault campaign.

State vector (rows of ``x``, shape ``(N_STATES, batch)``):

===  ==================  ====  ============================================
row  name                unit  meaning
===  ==================  ====  ============================================
0    engine_speed        rpm   crankshaft speed
1    turbocharger_speed  rpm   turbocharger rotor speed
2    p_ir                bar   inlet (charge air) receiver pressure
3    t_ir                K     inlet receiver temperature
4    p_er                bar   exhaust receiver pressure
5    t_er                K     exhaust receiver temperature
6    rack                %     fuel rack actual position
7    ewg                 %     waste gate actual position
8    gvu                 %     GVU valve actual position
9    p_gm                bar   gas manifold pressure
===  ==================  ====  ============================================

Receivers are filling-and-emptying control volumes (mass and energy):
``dm/dt = sum m_in - sum m_out``, ``dU/dt = sum m_in h_in - sum m_out h - Q``
written for pressure and temperature of an ideal gas.
"""

from __future__ import annotations

from ..tomlio import read_toml
from dataclasses import dataclass

import numpy as np

from .actuators import actuator_rates
from .charge_air import charge_air_cooler, compressor_pressure_ratio
from .compressor import Compressor
from .cylinder import T_REF, closed_cycle, cylinder_exit_temperature, gas_exchange, shaft_power
from .emissions import co2_flow, engine_nox
from .fuel import fuel_admission, heat_release
from .receivers import exhaust_receiver_inflow, gas_manifold, receiver_rates
from .shaft import crankshaft_acceleration, turbocharger_acceleration
from .spec import EngineSpec
from .turbine import Turbine
from .xp import NUMPY

def _thermal() -> dict:
    """The parsed ``engine_thermal.toml`` of the engine in force (figures acting only away from fired operation)."""
    from ..engines import active

    return read_toml(active().thermal, what="engine thermal data file (engine_thermal.toml)")


N_STATES = 10
(ENGINE_SPEED, TC_SPEED, P_IR, T_IR, P_ER, T_ER, RACK, EWG, GVU, P_GM) = range(N_STATES)
STATE_NAMES = ("engine_speed", "turbocharger_speed", "p_ir", "t_ir", "p_er", "t_er", "rack", "ewg", "gvu", "p_gm")

#: ISO 3046 reference diesel LHV for the diesel-equivalent BSFC in gas mode [MJ/kg].
REFERENCE_DIESEL_LHV = 42.7


@dataclass
class Conditions:
    """Boundary conditions, arrays over the batch.

    Attributes
    ----------
    ambient_temperature : ndarray  [K]
    air_cooler_coolant_temperature : ndarray  [K]
    gvu_gas_pressure : ndarray  [bar]
    diesel_lhv : ndarray  [MJ/kg]
    gas_lhv : ndarray  [MJ/kg]
    """

    ambient_temperature: np.ndarray
    air_cooler_coolant_temperature: np.ndarray
    gvu_gas_pressure: np.ndarray
    diesel_lhv: np.ndarray
    gas_lhv: np.ndarray


@dataclass
class PlantHealth:
    """Condition of the engine's parts as multipliers of healthy plant figures [-].

    Every attribute is 1.0 for a healthy engine (the plant then gives
    bit-identical results to a plant without degradation); a float for one
    engine, or an array over the batch (one value per engine). Set by
    :mod:`dftwin.faults.degradation` from the scenario's degradations.

    Attributes
    ----------
    compressor_flow : float or ndarray
        Compressor map flow capacity (fouling) [-].
    compressor_efficiency : float or ndarray
        Compressor peak efficiency [-].
    turbine_efficiency : float or ndarray
        Turbine peak efficiency [-].
    turbine_area : float or ndarray
        Turbine nozzle-ring effective flow area (Stodola coefficient) [-].
    cooler_ntu : float or ndarray
        Charge air cooler number of transfer units, i.e. its conductance UA
        (air-side fouling adds a thermal resistance) [-].
    cooler_pressure_loss : float or ndarray
        Charge air cooler air-side pressure-loss fraction [-] (>= 1 when fouled).
    filter_resistance : float or ndarray
        Air filter / silencer pressure loss relative to the clean filter's [-]
        (> 1 when clogged).
    combustion : float or ndarray
        Share of the fuel energy the cylinders release [-] (weak injectors).
    trapped_charge : float or ndarray
        Share of the charge that stays trapped through compression and
        combustion [-] (exhaust valve leakage / blow-by): scales the charge of
        the closed cycle and its work.
    """

    compressor_flow: object = 1.0
    compressor_efficiency: object = 1.0
    turbine_efficiency: object = 1.0
    turbine_area: object = 1.0
    cooler_ntu: object = 1.0
    cooler_pressure_loss: object = 1.0
    filter_resistance: object = 1.0
    combustion: object = 1.0
    trapped_charge: object = 1.0


@dataclass
class Actuation:
    """What the actuators are told, arrays over the batch.

    Attributes
    ----------
    rack : ndarray
        Fuel rack command [%] (main diesel injection; 0 in gas mode).
    gas_duration : ndarray
        Gas admission valve opening time [ms] (0 in diesel mode).
    waste_gate : ndarray
        Waste gate command [% open].
    gvu_valve : ndarray
        GVU pressure-control valve command [% open].
    gas_mode : ndarray of bool
        True where the engine burns gas (pilot + gas), False for diesel.
    load_torque : ndarray
        Shaft load torque [N m].
    gas_leak : ndarray
        Gas leaking out of the gas manifold [kg/s].
    fuel_on : ndarray of bool
        False after a shutdown: no fuel at all.
    """

    rack: np.ndarray
    gas_duration: np.ndarray
    waste_gate: np.ndarray
    gvu_valve: np.ndarray
    gas_mode: np.ndarray
    load_torque: np.ndarray
    gas_leak: np.ndarray
    fuel_on: np.ndarray


class Plant:
    """Thermodynamic plant of a four-stroke dual-fuel engine with one turbocharger.

    Parameters
    ----------
    spec : EngineSpec, optional
        Engine data (default: Wärtsilä 9L50DF, ``data/engine_9l50df.toml``).
    """

    def __init__(self, spec: EngineSpec | None = None) -> None:
        self.spec = spec or EngineSpec.load()
        s = self.spec
        e = s["engine"]
        self.cylinders = e["cylinders"]
        self.rated_power_kw = e["rated_power"]
        self.rated_speed = e["rated_speed"]
        self.inertia = e["inertia"]
        self.v_swept_cyl = s.derived["swept_volume_cylinder"]
        self.v_swept = s.derived["swept_volume"]
        self.stroke = e["stroke"]
        self.cycles_per_rev = s.derived["cycles_per_rev"]
        a = s["ambient"]
        self.p_amb = a["pressure"]
        self.dp_filter = a["filter_pressure_loss"]
        self.dp_back = a["exhaust_back_pressure"]
        self.r_a, self.cp_a = s["air"]["gas_constant"], s["air"]["cp"]
        self.r_e, self.cp_e = s["exhaust"]["gas_constant"], s["exhaust"]["cp"]
        self.cv_a, self.cv_e = self.cp_a - self.r_a, self.cp_e - self.r_e
        fd, fg = s["fuel"]["diesel"], s["fuel"]["gas"]
        self.afr_d, self.afr_g = fd["stoichiometric_air_fuel_ratio"], fg["stoichiometric_air_fuel_ratio"]
        self.co2_d, self.co2_g50 = fd["co2_per_kg"], fg["co2_per_kg_at_50mj"]
        self.eta_comb_d, self.eta_comb_g = fd["combustion_efficiency"], fg["combustion_efficiency"]
        self.r_gas, self.t_gas = fg["gas_constant"], fg["manifold_temperature"]
        c = s["cylinder"]
        self.r_c = c["effective_compression_ratio"]
        self.n_c = c["compression_polytropic_exponent"]
        self.n_e = c["expansion_polytropic_exponent"]
        self.dt_intake = c["intake_heating"]
        self.cv_cyl = c["cv_cylinder"]
        self.eta_vol = c["volumetric_efficiency"]
        self.scavenge_coefficient = c["scavenge_flow_coefficient"]
        self.fmep = (c["friction_fmep_constant"], c["friction_fmep_per_pmax"], c["friction_fmep_per_piston_speed"])
        self.r_geo = c["geometric_compression_ratio"]
        self.r_exp = c["expansion_ratio"]
        self.v_tdc = self.v_swept_cyl / (self.r_geo - 1.0)
        cd, cg = c["diesel"], c["gas"]
        self.cvf = (cd["constant_volume_fraction"], cg["constant_volume_fraction"])
        self.cvf_exp = c["constant_volume_load_exponent"]
        self.wall = (cd["wall_heat_fraction"], cg["wall_heat_fraction"])
        self.pilot_per_cycle = cg["pilot_fuel_per_cycle"]
        self.q_ref = c["reference_fuel_energy_per_cycle"]
        self.wall_exp = c["wall_heat_load_exponent"]
        self.slip_exp = cg["unburnt_load_exponent"]
        self.max_unburnt = cg["max_unburnt_fraction"]
        n = s["nox"]
        self.nox_coef = (cd["nox_coefficient"], cg["nox_coefficient"])
        self.nox_ta = n["activation_temperature"]
        self.nox_cp = (n["cp_products_diesel"], n["cp_products_gas"])
        f = s["fuel_system"]
        self.rack_gain = f["rack_fuel_per_percent"]
        self.tau_rack = f["rack_time_constant"]
        self.gav_coefficient = f["gav_flow_coefficient"]
        self.gav_max = f["gav_max_duration"]
        self.v_gm = f["gas_manifold_volume"]
        self.gvu_coefficient = f["gvu_flow_coefficient"]
        self.tau_gvu = f["gvu_valve_time_constant"]
        self.p_vent = f["diesel_vent_pressure"]
        self.tau_vent = f["vent_time_constant"]
        tc = s["turbocharger"]
        self.j_tc = tc["inertia"]
        self.eta_mech_tc = tc["mechanical_efficiency"]
        self.tau_ewg = tc["waste_gate"]["time_constant"]
        self.compressor = Compressor(s)
        self.turbine = Turbine(s)
        cac = s["charge_air_cooler"]
        self.ntu_d, self.ntu_exp, self.cac_flow = cac["design_ntu"], cac["ntu_flow_exponent"], cac["design_flow"]
        self.cac_dp = cac["pressure_loss_fraction"]
        self.cac_t_open = cac["thermostat_opening_temperature"]
        self.cac_band = cac["thermostat_band"]
        self.cac_min_flow = cac["thermostat_minimum_flow"]
        self.cac_valve_exp = cac["ntu_coolant_flow_exponent"]
        r = s["receivers"]
        self.v_ir, self.v_er = r["inlet_volume"], r["exhaust_volume"]
        self.er_loss = r["exhaust_heat_loss"]
        self.t_wall_warm = _thermal()["cylinder"]["warm_wall_temperature"]
        self.health = PlantHealth()


    # ------------------------------------------------------------------ physics
    def evaluate(self, x, u: Actuation, cond: Conditions, xp=NUMPY):
        """Time derivatives of the state and every plant output at state ``x``.

        The plant is the chain of sub-models below, each one function with its own
        docstring: :func:`~.charge_air.compressor_pressure_ratio`,
        :meth:`Compressor.operate <.compressor.Compressor.operate>`,
        :func:`~.charge_air.charge_air_cooler`, :func:`~.cylinder.gas_exchange`,
        :func:`~.fuel.fuel_admission`, :func:`~.fuel.heat_release`,
        :func:`~.cylinder.closed_cycle`, :func:`~.cylinder.shaft_power`,
        :func:`~.cylinder.cylinder_exit_temperature`,
        :meth:`Turbine.operate <.turbine.Turbine.operate>` (turbine and waste gate),
        :func:`~.receivers.exhaust_receiver_inflow`, :func:`~.receivers.gas_manifold`,
        :func:`~.shaft.crankshaft_acceleration`, :func:`~.shaft.turbocharger_acceleration`,
        :func:`~.receivers.receiver_rates` (inlet and exhaust receivers),
        :func:`~.actuators.actuator_rates`, :func:`~.emissions.engine_nox`,
        :func:`~.emissions.co2_flow`.

        Parameters
        ----------
        x : ndarray, shape (N_STATES, batch)
            State (see module docstring for rows and units).
        u : Actuation
            Actuator commands and load.
        cond : Conditions
            Boundary conditions.

        xp : namespace
            :data:`~dftwin.engine.xp.NUMPY` for arrays over a batch (default),
            :data:`~dftwin.engine.xp.SCALAR` when ``x`` rows, ``u`` and ``cond``
            hold Python floats (one engine, fast).

        Returns
        -------
        dxdt : tuple of N_STATES arrays (or floats)
            Time derivatives [unit of the state per s].
        out : dict of ndarray
            Plant outputs under SIGNALS.md names and units, plus internal terms
            (``q_*`` heat flows [kW]) used by the energy balance.
        """
        n_e = xp.maximum(x[ENGINE_SPEED], 1.0)
        n_tc = xp.maximum(x[TC_SPEED], 1.0)
        p_ir, t_ir, p_er, t_er = x[P_IR], x[T_IR], x[P_ER], x[T_ER]
        rack, ewg, gvu, p_gm = x[RACK], x[EWG], x[GVU], x[P_GM]
        gas = u.gas_mode > 0.5
        on = u.fuel_on > 0.5
        diesel_on = xp.where(gas, False, on)
        gas_on = xp.where(gas, on, False)
        t_amb = cond.ambient_temperature
        hl = self.health
        cp_a, cp_e, r_a = self.cp_a, self.cp_e, self.r_a

        # Air filter, compressor and charge air cooler
        p_c_in, pr_c = compressor_pressure_ratio(p_ir, self.p_amb, self.dp_filter, hl.filter_resistance, self.cac_dp,
                                                 hl.cooler_pressure_loss)
        m_c, eta_c, t_c_out, pow_c = self.compressor.operate(
            n_tc, pr_c, t_amb, p_c_in, xp, flow_factor=hl.compressor_flow, efficiency_factor=hl.compressor_efficiency)
        t_cac, q_cac = charge_air_cooler(
            m_c, t_c_out, t_ir, cond.air_cooler_coolant_temperature, hl.cooler_ntu, self.ntu_d, self.ntu_exp,
            self.cac_flow, self.cac_t_open, self.cac_band, self.cac_min_flow, self.cac_valve_exp, cp_a, xp)

        # Gas exchange: trapped air and valve-overlap scavenging
        cyc_rate, m_trap_cyc, m_trap, m_scav = gas_exchange(
            n_e, p_ir, t_ir, p_er, self.cylinders, self.cycles_per_rev, self.eta_vol, self.v_swept_cyl, r_a,
            self.scavenge_coefficient, xp)
        m_air = m_trap + m_scav

        # Fuel and heat release
        lhv_d, lhv_g = cond.diesel_lhv * 1e6, cond.gas_lhv * 1e6
        m_d_cyc, m_p_cyc, m_g_cyc, gav_ms = fuel_admission(
            rack, u.gas_duration, p_gm, p_ir, diesel_on, gas_on, self.rack_gain, self.pilot_per_cycle, self.gav_max,
            self.gav_coefficient, self.t_gas, xp)
        m_dsl = m_d_cyc * cyc_rate
        m_pil = m_p_cyc * cyc_rate
        m_gas = m_g_cyc * cyc_rate
        q_fuel_cyc, q_burn_cyc, q_wall_cyc, cvf = heat_release(
            m_d_cyc, m_p_cyc, m_g_cyc, lhv_d, lhv_g, gas, hl.combustion, self.q_ref, self.eta_comb_d, self.eta_comb_g,
            self.slip_exp, self.max_unburnt, self.wall[0], self.wall[1], self.wall_exp, self.cvf[0], self.cvf[1],
            self.cvf_exp, xp)
        q_net_cyc = q_burn_cyc - q_wall_cyc

        # Closed cycle, pumping and friction
        t1 = t_ir + self.dt_intake
        w_cyc, p_max, t2 = closed_cycle(
            p_ir, t1, m_trap_cyc, m_d_cyc + m_p_cyc + m_g_cyc, q_net_cyc, cvf, hl.trapped_charge, self.r_c,
            self.r_exp, self.n_c, self.n_e, self.cv_cyl, r_a, self.v_tdc, xp)
        p_ind, p_fric, p_brake = shaft_power(
            w_cyc, p_ir, p_er, p_max, n_e, cyc_rate, on, self.v_swept_cyl, self.v_swept, self.stroke,
            self.cycles_per_rev, self.fmep[0], self.fmep[1], self.fmep[2], xp)
        m_cyl_out, t_cyl_out, q_from_walls = cylinder_exit_temperature(
            m_trap, m_dsl, m_pil, m_gas, t_ir, t1, q_net_cyc * cyc_rate, p_ind, cp_a, cp_e, self.t_wall_warm, xp)

        # Turbine and waste gate; what enters the exhaust receiver
        m_t, m_wg, pow_t, eta_t, t_to = self.turbine.operate(
            n_tc, p_er, t_er, self.p_amb + self.dp_back, ewg, xp, area_factor=hl.turbine_area,
            efficiency_factor=hl.turbine_efficiency)
        h_in, m_in, q_er_loss = exhaust_receiver_inflow(m_cyl_out, t_cyl_out, m_scav, t_ir, t_amb, self.er_loss, cp_a,
                                                        cp_e, xp)
        m_out = m_t + m_wg

        # Gas manifold: GVU in, GAVs and leak out; vented in diesel mode
        gvu_flow, d_p_gm = gas_manifold(p_gm, gvu, cond.gvu_gas_pressure, m_gas, u.gas_leak, gas, self.gvu_coefficient,
                                        self.t_gas, self.r_gas, self.v_gm, self.p_vent, self.tau_vent, xp)

        # Derivatives
        d_engine_speed = crankshaft_acceleration(x[ENGINE_SPEED], n_e, p_brake, u.load_torque, self.inertia, xp)
        d_tc_speed = turbocharger_acceleration(x[TC_SPEED], n_tc, pow_t, pow_c, self.eta_mech_tc, self.j_tc, xp)
        # inlet receiver (air): cooled compressor air in, cylinder air out
        d_p_ir, d_t_ir = receiver_rates(p_ir, t_ir, self.v_ir, r_a, self.cv_a,
                                        m_c * cp_a * t_cac - m_air * cp_a * t_ir, m_c, m_air)
        # exhaust receiver: U = m cv T = m (h - R T); with h referenced to T_REF the balance reads
        # d(p V / (gamma - 1))/dt = sum m_in h_in - sum m_out h_out (h = cp T on its own scale)
        d_p_er, d_t_er = receiver_rates(p_er, t_er, self.v_er, self.r_e, self.cv_e,
                                        h_in + m_in * cp_e * T_REF - q_er_loss - m_out * cp_e * t_er, m_in, m_out)
        d_rack, d_ewg, d_gvu = actuator_rates(rack, ewg, gvu, u.rack, u.waste_gate, u.gvu_valve, gas, self.tau_rack,
                                              self.tau_ewg, self.tau_gvu, xp)

        dx = (d_engine_speed, d_tc_speed, d_p_ir, d_t_ir, d_p_er, d_t_er, d_rack, d_ewg, d_gvu, d_p_gm)

        # Outputs (SIGNALS.md names and units)
        p_b_kw = p_brake / 1e3
        p_safe = xp.maximum(p_b_kw, 1e-3)
        m_diesel_all = m_dsl + m_pil
        fuel_kw = (m_diesel_all * lhv_d + m_gas * lhv_g) / 1e3
        bsec = fuel_kw * 3600.0 / p_safe
        afr_mix = xp.maximum(self.afr_d * m_diesel_all + self.afr_g * m_gas, 1e-9)
        lam_trap = m_trap / afr_mix
        nox = engine_nox(t2, lam_trap, m_pil, fuel_kw, bsec, gas, lhv_d, lhv_g, self.afr_d, self.afr_g,
                         self.nox_coef[0], self.nox_coef[1], self.nox_cp[0], self.nox_cp[1], self.nox_ta, xp)
        co2_kg_s = co2_flow(m_diesel_all, m_gas, cond.gas_lhv, self.co2_d, self.co2_g50)
        out = {
            "engine_speed": n_e,
            "turbocharger_speed": n_tc,
            "diesel_rack_position": rack,
            "max_cylinder_pressure": p_max,
            "charge_air_pressure": p_ir,
            "charge_air_temperature": t_ir,
            "charge_air_mass_flow": m_air,
            "turbine_inlet_temperature": t_er,
            "turbine_outlet_temperature": t_to,
            "turbine_inlet_pressure": p_er,
            "waste_gate_opening": ewg,
            "gas_injection_duration": gav_ms,
            "gas_manifold_pressure": p_gm,
            "lambda": m_air / afr_mix,
            "nox": nox,
            "co2": co2_kg_s * 3.6e6 / p_safe,
            "brake_efficiency": 100.0 * p_b_kw / xp.maximum(fuel_kw, 1e-6),
            "bsfc": xp.where(gas, bsec / REFERENCE_DIESEL_LHV, m_dsl * 3.6e6 / p_safe),
            "bsec": bsec,
            "bmep": p_brake / (self.v_swept * n_e / 60.0 * self.cycles_per_rev) / 1e5,
            "brake_power": p_b_kw,
            "pilot_fuel_mass_flow": m_pil,
            "gas_mass_flow": m_gas,
            "diesel_mass_flow": m_dsl,
            "exhaust_gas_mass_flow": m_out,
            "gvu_valve_position": gvu,
            "compressor_mass_flow": m_c,
            "compressor_efficiency": eta_c,
            "turbine_efficiency": eta_t,
            "turbine_mass_flow": m_t,
            "waste_gate_mass_flow": m_wg,
            "gvu_mass_flow": gvu_flow,
            # energy terms [kW] for the energy balance
            "fuel_power": fuel_kw,
            "indicated_power": p_ind / 1e3,
            "friction_power": p_fric / 1e3,
            "q_wall": (q_wall_cyc * cyc_rate - q_from_walls) / 1e3,
            "q_unburnt": (q_fuel_cyc - q_burn_cyc) * cyc_rate / 1e3,
            "q_charge_air_cooler": q_cac / 1e3,
            "q_exhaust_receiver": q_er_loss / 1e3,
            "tc_mechanical_loss": (1.0 - self.eta_mech_tc) * pow_t / 1e3,
            "exhaust_enthalpy": m_out * cp_e * (t_to - T_REF) / 1e3,
            "air_enthalpy_in": m_c * cp_a * (t_amb - T_REF) / 1e3,
            "compressor_power": pow_c / 1e3,
            "turbine_power": pow_t / 1e3,
        }
        return dx, out

    def rated_torque(self) -> float:
        """Torque at MCR [N m]."""
        return self.spec.derived["rated_torque"]
