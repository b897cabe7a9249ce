"""The load the engine accepts: a loading / unloading ramp on the demanded load.

A lean-burn gas engine cannot take a large instant load step: the
turbocharger lags, the air-fuel ratio falls towards the knock limit and the
exhaust temperatures soar (on the twin an instant 50 -> 75 % gas step reaches
lambda 1.08 and 1232 K at the turbine inlet). The ECS / power management
system therefore loads the engine along the maker's ramp; a demand beyond it
is taken over time. Rates: ``data/protection.toml`` ``[load_acceptance]``.
"""

from __future__ import annotations


class LoadAcceptance:
    """Rate limiter from the demanded load to the load the engine takes.

    Parameters
    ----------
    config : dict
        The ``[load_acceptance]`` table: ``gas_increase``, ``gas_decrease``,
        ``diesel_increase``, ``diesel_decrease`` [% MCR / s].
    initial : float
        Load at the start [% MCR].
    """

    def __init__(self, config: dict, initial: float) -> None:
        self.rates = {
            True: (float(config["gas_increase"]), float(config["gas_decrease"])),
            False: (float(config["diesel_increase"]), float(config["diesel_decrease"])),
        }
        self.applied = float(initial)
        #: With a fuel actuator fault, load is shed while the speed is below the setpoint by this [pu].
        self.speed_band = float(config.get("fuel_fault_speed_band", 0.01))

    def update(self, demand: float, gas_mode: bool, dt: float) -> float:
        """Applied load [% MCR] after one step ``dt`` [s] towards ``demand`` [% MCR]."""
        up, down = self.rates[bool(gas_mode)]
        a = self.applied
        if demand > a:
            a = min(demand, a + up * dt)
        elif demand < a:
            a = max(demand, a - down * dt)
        self.applied = a
        return a


class FuelFaultLoadShare:
    """Load share of a set whose fuel actuator does not follow its command.

    The governor has lost its authority, so the power management system
    holds the bus frequency by moving load between this set and the other
    sets (or the consumers): a speed droop with a slow frequency restoration,
    the load share the PMS commands of a set in parallel operation::

        e      = (n - n_set) / n_set                          [pu]
        L_ref += 100 e / droop * dt / reset_time              [% MCR]
        L      = lag(clip(L_ref + 100 e / droop, 0, min(demand, max_load)))

    The speed ``n`` is the vote of the independent pickups. With a constant
    torque load the held fuel actuator fixes the engine torque; the droop
    makes the load torque rise with speed, so the set settles where its
    torque is carried, up to the demanded load (the other sets cannot be
    assumed to give up load: a fuel actuator held above the need lets the
    speed rise to the independent overspeed trip, the safe action of IACS UR
    M3). A bang-bang shed-and-restore along the loading ramps
    limit-cycles instead: twin, fuel rack held at 50 % at 80 % load, the speed
    swung 469 -> 591 rpm). Numbers: ``data/protection.toml``
    ``[load_acceptance]`` ``fuel_fault_*``.

    Parameters
    ----------
    config : dict
        ``fuel_fault_droop`` [pu], ``fuel_fault_reset_time`` [s],
        ``fuel_fault_lag`` [s], ``fuel_fault_max_load`` [% MCR].
    initial : float
        Load when the fault is confirmed [% MCR].
    """

    def __init__(self, config: dict, initial: float) -> None:
        self.droop = float(config["fuel_fault_droop"])
        self.reset_time = float(config["fuel_fault_reset_time"])
        self.lag = float(config["fuel_fault_lag"])
        self.max_load = float(config["fuel_fault_max_load"])
        self.reference = float(initial)
        self.applied = float(initial)

    def update(self, speed: float, setpoint: float, dt: float, demand: float | None = None) -> float:
        """Load share [% MCR] after one step ``dt`` [s] at the voted ``speed`` and its ``setpoint`` [rpm],
        at most the ``demand`` [% MCR] (None: ``max_load``)."""
        import math

        if not (math.isfinite(speed) and setpoint > 0.0):
            return self.applied
        top = self.max_load if demand is None else min(float(demand), self.max_load)
        e = (speed - setpoint) / setpoint
        share = 100.0 * e / self.droop
        self.reference = min(max(self.reference + share * dt / self.reset_time, 0.0), top)
        target = min(max(self.reference + share, 0.0), top)
        self.applied += (target - self.applied) * (1.0 - math.exp(-dt / self.lag))
        return self.applied
