"""Turbocharger compressor: a parametric ellipse map scaled to the design point.

Speed lines of a centrifugal compressor are represented by quarter ellipses
(Moraal & Kolmanovsky, "Turbocharger modeling for automotive control
applications", SAE 1999-01-0908):

    (PR - 1) / (A s^2) + (m_c / (B s))^2 = 1,

with ``s`` the corrected speed ratio N/N_d * sqrt(T_ref/T_in) and ``m_c`` the
corrected mass flow. ``A`` (zero-flow pressure rise at design speed) and ``B``
(choke flow at design speed) follow from the design point: the design pressure
ratio lies at ``design_rise_fraction`` of the zero-flow rise. A hotter inlet
lowers the corrected speed and the corrected flow: the ambient effect on the
compressor comes from this similarity scaling alone.
"""

from __future__ import annotations

import math

from .xp import NUMPY


class Compressor:
    """Compressor map of the engine data file section ``[turbocharger.compressor]``."""

    def __init__(self, spec) -> None:
        c = spec["turbocharger"]["compressor"]
        self.n_design = spec["turbocharger"]["design_speed"]  # rpm
        self.t_ref = c["reference_temperature"]  # K
        self.p_ref = spec["ambient"]["pressure"]  # bar
        frac = c["design_rise_fraction"]
        self.cp = spec["air"]["cp"]
        self.kappa = spec["air"]["gas_constant"] / self.cp  # (gamma-1)/gamma
        #: speed-line head term: "pressure_rise" (PR - 1) or "isentropic" (PR^kappa - 1, the isentropic
        #: enthalpy rise over cp T_in: the head a centrifugal stage makes goes as its tip speed squared)
        self.head_law = c.get("speed_line_head", "pressure_rise")
        if self.head_law not in ("pressure_rise", "isentropic"):
            raise ValueError(f"turbocharger.compressor.speed_line_head: {self.head_law!r}; allowed 'pressure_rise' or 'isentropic'")
        self.rise = self._head(c["design_pressure_ratio"]) / frac  # -, zero-flow head at s = 1
        # (math, not numpy: a numpy scalar here would turn every single-engine float into np.float64)
        self.choke = c["design_flow"] / math.sqrt(1.0 - frac)  # kg/s corrected, at s = 1
        self.design_flow = c["design_flow"]
        self.eta_max = c["peak_efficiency"]
        self.k_flow = c["efficiency_flow_curvature"]
        self.k_speed = c["efficiency_speed_curvature"]

    def _head(self, pressure_ratio, xp=None):
        """Head term of the speed lines [-] for a total pressure ratio [-] (``speed_line_head``)."""
        if self.head_law == "pressure_rise":
            return pressure_ratio - 1.0
        if xp is None:
            return pressure_ratio ** self.kappa - 1.0
        return xp.maximum(pressure_ratio, 1e-9) ** self.kappa - 1.0

    def operate(self, speed, pressure_ratio, t_in, p_in, xp=NUMPY, flow_factor=1.0, efficiency_factor=1.0):
        """Flow, efficiency, outlet temperature and power at a speed and pressure ratio.

        Parameters
        ----------
        speed : array_like
            Rotor speed [rpm].
        pressure_ratio : array_like
            Total outlet / inlet pressure [-].
        t_in : array_like
            Inlet temperature [K].
        p_in : array_like
            Inlet pressure [bar].
        flow_factor : float or array_like
            Flow capacity of the map relative to the healthy one [-] (fouling
            shifts the speed lines and the efficiency island to less flow); 1.0
            is the healthy map (bit-identical results).
        efficiency_factor : float or array_like
            Peak efficiency relative to the healthy one [-]; 1.0 healthy.

        Returns
        -------
        mass_flow [kg/s], efficiency [-], outlet temperature [K], power [W]
        """
        theta = xp.sqrt(t_in / self.t_ref)
        s = xp.maximum(speed / self.n_design / theta, 1e-3)
        head = xp.clip(self._head(pressure_ratio, xp) / (self.rise * s * s), 0.0, 1.0)
        m_corr = self.choke * flow_factor * s * xp.sqrt(1.0 - head)
        m = m_corr * (p_in / self.p_ref) / theta
        x = m_corr / (self.design_flow * flow_factor * s) - 1.0
        eta_max = self.eta_max * efficiency_factor
        eta = xp.clip(eta_max - self.k_flow * x * x - self.k_speed * (s - 1.0) ** 2, 0.45, eta_max)
        dt_is = t_in * (xp.maximum(pressure_ratio, 1.0) ** self.kappa - 1.0)
        t_out = t_in + dt_is / eta
        power = m * self.cp * (t_out - t_in)
        return m, eta, t_out, power
