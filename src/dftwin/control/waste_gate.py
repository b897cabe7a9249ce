"""Exhaust waste gate (EWG) controller: PI on the measured boost against a load table.

Gas mode only; in diesel mode the EWG is closed (paper, case U-1). The UDS may
*impose* an opening (paper U-2: the EWG is driven to its DD-model reference
opening to reveal the boost sensor error); on release the integrator starts
from the imposed opening (bumpless).
"""

from __future__ import annotations

import numpy as np

from ..engine.xp import NUMPY
from .pid import PID
from .tables import Table1D


class WasteGateController:
    """Boost-pressure PI controller acting on the EWG opening [%]."""

    def __init__(self, config: dict, batch: int, xp=NUMPY) -> None:
        self.xp = xp
        self.table = Table1D(config["load"], config["charge_air_pressure"], "waste_gate", xp)
        # positive error (boost below target) must close the EWG: negate the gains
        self.pid = PID(-config["kp"], -config["ki"], -config["kd"], 0.0, 100.0, batch, xp=xp)
        self.k = float(config.get("valve_characteristic_exponent", 1.0))
        #: Opening imposed by the UDS [%], NaN where the controller is in charge.
        self.imposed = float("nan") if xp.scalar else np.full(batch, np.nan)

    def to_area(self, opening):
        """Valve opening [%] -> flow area [% of full]."""
        return 100.0 * (opening / 100.0) ** self.k

    def to_opening(self, area):
        """Flow area [% of full] -> valve opening [%]."""
        return 100.0 * (area / 100.0) ** (1.0 / self.k)

    def setpoint(self, load):
        """Boost target [bar abs] at demanded ``load`` [%]."""
        return self.table(load)

    def update(self, boost_measured, load, gas_mode, dt: float):
        """EWG opening command [%] from the measured boost [bar]."""
        xp = self.xp
        sp = self.table(load)
        error = (sp - boost_measured) / sp
        area = self.pid.update(error, dt)
        out = self.to_opening(area)
        imposed = xp.logical_not(xp.isnan(self.imposed))
        if (imposed if xp.scalar else imposed.any()):
            # bumpless: the integrator tracks the imposed opening
            self.pid.integral = xp.where(imposed, self.to_area(xp.where(imposed, self.imposed, 0.0)) - self.pid.kp * error,
                                         self.pid.integral)
            out = xp.where(imposed, self.imposed, out)
        # diesel mode: closed, integrator parked at 0
        self.pid.integral = xp.where(gas_mode, self.pid.integral, 0.0)
        return xp.where(gas_mode, out, 0.0), sp
