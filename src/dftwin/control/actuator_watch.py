"""Loop-side actuator watch: command versus position of every fuel, air and gas actuator.

The ECS's own watch of the fuel rack, the gas admission valves (GAVs), the
exhaust waste gate (EWG) and the GVU control valve; it runs whether the EDS
runs or not (the EDS's actuator monitor gets the same command/position pairs,
and suspends its corrections while any error lasts). An actuator whose
position (for the GAVs: the delivered opening duration) differs from its
command by more than ``threshold`` per cent of full scale for
``response_time`` seconds is an actuator fault (latched). Per-actuator
thresholds in ``overrides``. Numbers: ``data/protection.toml``
``[actuator_watch]``.
"""

from __future__ import annotations

import math

from .hunting import LagMeter


class ActuatorWatch:
    """Command-following check of the actuators of one engine.

    Parameters
    ----------
    config : dict
        ``threshold`` [% of full scale], ``response_time`` [s].
    """

    def __init__(self, config: dict, dt: float = 0.02, time_constants: dict[str, float] | None = None) -> None:
        self.threshold = float(config["threshold"])
        self.response_time = float(config["response_time"])
        #: {actuator: (threshold [% of full scale], response time [s])} where it differs from the default.
        self.overrides = {name: (float(v.get("threshold", self.threshold)), float(v.get("response_time", self.response_time)))
                          for name, v in (config.get("overrides") or {}).items() if name != "source"}
        self._since: dict[str, float] = {}
        self.faulty: dict[str, float] = {}
        lag = config.get("lag")
        #: Fuel actuators whose position must follow the command's changes (a lag makes the governor hunt).
        self._lag = {}
        if lag is not None:
            n, h = int(round(float(lag["window"]) / dt)), int(round(float(lag["step"]) / dt))
            self._lag = {name: LagMeter(n, h) for name in lag["actuators"]}
            self.lag_ratio = float(lag["ratio"])
            self.lag_moving = float(lag["moving"])
        self.lagging: dict[str, float] = {}
        #: Response check: the position against the actuator's own first-order response to its command.
        resp = config.get("response")
        self._response: dict[str, float] = {}
        self._expected: dict[str, float] = {}
        self._resp_since: dict[str, float] = {}
        if resp is not None and time_constants:
            self.response_threshold = float(resp["threshold"])
            self.response_confirm = float(resp["time"])
            self._response = {name: 1.0 - math.exp(-dt / float(time_constants[name]))
                              for name in resp["actuators"] if name in time_constants}
        #: How each faulty actuator was found: "command" or "response".
        self.how: dict[str, str] = {}

    def update_lag(self, pairs: dict[str, tuple[float, float]]) -> list[tuple[str, float]]:
        """Lag check of the fuel actuators: does the position follow the command's changes?

        Parameters
        ----------
        pairs : dict
            ``{name: (command, position)}`` [% of full scale], every control step.

        Returns
        -------
        list of (str, float)
            Newly lagging actuators and their ratio (see :class:`dftwin.control.hunting.LagMeter`).
        """
        new = []
        for name, meter in self._lag.items():
            if name in self.lagging or name not in pairs:
                continue
            cmd, pos = pairs[name]
            meter.update(pos, cmd)
            if meter.spread() > self.lag_moving:
                r, moving = meter.ratio()
                if moving > self.lag_moving and r > self.lag_ratio:
                    self.lagging[name] = r
                    new.append((name, r))
        return new

    def update_response(self, t: float, pairs: dict[str, tuple[float, float]]) -> list[tuple[str, float]]:
        """Response check: position versus the first-order response of the actuator to its command.

        ``x_hat += (clip(command, 0, 100) - x_hat) (1 - exp(-dt / tau))`` with the actuator's time
        constant ``tau`` (engine data); a residual ``position - x_hat`` beyond ``threshold`` [% of full
        scale] for ``time`` [s] is an actuator that does not respond as it should (a delay, a sticking
        positioner), found also where the command-following check's 10 % are never reached.

        Returns
        -------
        list of (str, float)
            Newly faulty actuators and their residual [% of full scale].
        """
        new = []
        for name, a in self._response.items():
            if name in self.faulty or name not in pairs:
                continue
            cmd, pos = pairs[name]
            if not (math.isfinite(cmd) and math.isfinite(pos)):
                self._expected.pop(name, None)
                continue
            x = self._expected.get(name, pos)
            x += (min(max(cmd, 0.0), 100.0) - x) * a
            self._expected[name] = x
            r = pos - x
            if abs(r) > self.response_threshold:
                s = self._resp_since.setdefault(name, t)
                if t - s >= self.response_confirm - 1e-9:
                    self.faulty[name] = r
                    self.how[name] = "response"
                    new.append((name, r))
            else:
                self._resp_since.pop(name, None)
        return new

    def limits(self, name: str) -> tuple[float, float]:
        """(threshold [% of full scale], response time [s]) of actuator ``name``."""
        return self.overrides.get(name, (self.threshold, self.response_time))

    def update(self, t: float, pairs: dict[str, tuple[float, float]]) -> list[tuple[str, float]]:
        """Check ``{name: (command, position)}`` [% of full scale]; return newly faulty ``(name, error)``."""
        new = []
        for name, (cmd, pos) in pairs.items():
            if name in self.faulty or not (math.isfinite(cmd) and math.isfinite(pos)):
                continue
            err = pos - cmd
            thr, resp = self.limits(name)
            if abs(err) > thr:
                s = self._since.setdefault(name, t)
                if t - s >= resp - 1e-9:
                    self.faulty[name] = err
                    self.how[name] = "command"
                    new.append((name, err))
            else:
                self._since.pop(name, None)
        return new
