"""Gas valve unit (GVU) pressure controller: PI holding the gas manifold pressure.

The setpoint comes from a load table (50DF project guide: gas pressure at the
engine inlet rises with load). Gains by the Ziegler-Nichols closed-loop rule
for a PI controller: Kp = 0.45 Ku, Ti = Tu / 1.2, with the ultimate gain Ku and
period Tu measured on the twin (``python tools/tune_gvu.py``).
"""

from __future__ import annotations


from ..engine.xp import NUMPY
from .pid import PID
from .tables import Table1D


def ziegler_nichols_pi(ultimate_gain: float, ultimate_period: float) -> tuple[float, float]:
    """PI gains (kp, ki) from the ultimate gain and period (Ziegler & Nichols 1942).

    Kp = 0.45 Ku, Ti = Tu / 1.2, Ki = Kp / Ti.
    """
    kp = 0.45 * ultimate_gain
    ti = ultimate_period / 1.2
    return kp, kp / ti


class GasPressureController:
    """GVU valve opening [%] from the measured gas manifold pressure [bar]."""

    def __init__(self, config: dict, batch: int, xp=NUMPY) -> None:
        self.xp = xp
        self.table = Table1D(config["load"], config["gas_manifold_pressure"], "gvu", xp)
        self.kp, self.ki = ziegler_nichols_pi(config["ultimate_gain"], config["ultimate_period"])
        self.pid = PID(self.kp, self.ki, 0.0, 0.0, 100.0, batch, xp=xp)

    def setpoint(self, load):
        """Gas manifold pressure target [bar abs] at demanded ``load`` [%]."""
        return self.table(load)

    def update(self, p_manifold_measured, load, gas_mode, dt: float):
        sp = self.table(load)
        out = self.pid.update(sp - p_manifold_measured, dt)
        self.pid.integral = self.xp.where(gas_mode, self.pid.integral, 0.0)
        return self.xp.where(gas_mode, out, 0.0), sp
