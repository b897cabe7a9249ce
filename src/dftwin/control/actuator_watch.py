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

Delay check (``[actuator_watch.delay]``): a transport delay of an actuator moves
its position exactly as the healthy actuator would, only later; at constant load
the error it leaves against the command stays within the command's own small
fluctuation, below any fixed threshold. The check compares the position with the
expected healthy response of the actuator to its command (the command itself for
the gas admission valves, which follow at once; a first-order lag of the
actuator's time constant for the others) and estimates the lag between the two
by least squares (:func:`best_lag`): a lag of at least ``min_lag`` whose fit
leaves at most ``max_ratio`` of the unshifted fit's residual, found on
``confirm`` successive judgements, is a delayed actuator. It is judged only
while the expected response moves by more than ``min_motion`` (standard
deviation over the window, % of full scale): below it the delay is not
observable from the position feedback.

Lag check (``[actuator_watch.lag]``, the fuel actuators): the position's changes
against the changes of the actuator's *expected healthy response* to its command
(the command clipped to the stroke, through the actuator's first-order lag; the
GAVs follow at once), not the raw command: a fast move the governor commands
(the rack cut to 0 and back when the speed source is substituted) or a command
beyond the stroke would otherwise read as a lag of a healthy actuator (campaign
seed 2028 C2028-0504: a +32.9 % gain on the speed pickup, the rack ramped 0 ->
54 % in 0.5 s behind its 0.05 s lag, "fuel_rack lag").

Commanded moves (:meth:`ActuatorWatch.note_commanded_move`): while the ECS
itself commands a large fuel move it knows the cause of (the speed source
substituted, the limiter load share handing load to the PMS, a transfer of fuel
mode), and for ``commanded_move_hold`` seconds after, the lag check does not
judge and the governor's hunting is not blamed on the fuel actuator
(:meth:`ActuatorWatch.commanded_move`): the speed swings of the recovery are the
ECS's own doing (adversarial PF8-08: the EWG held open, gas trip, the diesel
limiter share engaged, three speed reversals in 20 s, "fuel_rack hunting"). The
command-following, response and delay checks keep judging (they compare the
position with the actuator's own response to the command, whatever moves it).
"""

from __future__ import annotations

import math

import numpy as np

from .hunting import LagMeter


def best_lag(x: np.ndarray, y: np.ndarray, max_k: int) -> tuple[int, float]:
    """Lag of ``x`` behind ``y`` by a linear least-squares fit at every lag.

    ``x[i] ~ a + b y[i - k]`` for ``k = 0 .. max_k`` over the last ``x.size - max_k`` samples of ``x``;
    the residual sum of squares of a straight-line fit is ``Sxx (1 - r_k^2)``.

    Parameters
    ----------
    x, y : ndarray
        Position and expected response, same length, one sample per control step [% of full scale].
    max_k : int
        Largest lag tried [samples] (``x.size > max_k + 2``).

    Returns
    -------
    (int, float)
        The lag of the least residual [samples] and that residual over the residual at lag 0 [-]
        (1 when the position does not move: nothing to fit).
    """
    n = x.size - max_k
    xs = x[max_k:] - x[max_k:].mean()
    sxx = float(xs @ xs)
    if not sxx > 0.0:
        return 0, 1.0
    # centred: the fit's constant absorbs it, and the windows' sums of squares below do not cancel
    # (a window of y flat to 1e-6 % next to a 44 % level left roundoff larger than its variance: a
    # negative residual, a healthy EWG "11.6 s behind its command", campaign seed 2028 C2028-0509)
    y = y - float(np.mean(y))
    # windows of y ending k samples earlier: y[max_k - k : max_k - k + n]; xs is centred, so
    # sum (y_w - mean y_w) xs = sum y_w xs (one correlation over all lags), and the windows' sums of
    # squares come from cumulative sums
    corr = np.correlate(y, xs, mode="valid")          # index j: window starting at j
    c1 = np.concatenate(([0.0], np.cumsum(y)))
    c2 = np.concatenate(([0.0], np.cumsum(y * y)))
    starts = max_k - np.arange(max_k + 1)              # lag k: the window starting at max_k - k
    s1 = c1[starts + n] - c1[starts]
    syy = (c2[starts + n] - c2[starts]) - s1 * s1 / n
    sxy = corr[starts]
    with np.errstate(divide="ignore", invalid="ignore"):
        rss = np.where(syy > 1e-12 * n, np.maximum(sxx - sxy * sxy / syy, 0.0), sxx)
    if rss[0] <= 1e-9 * sxx:  # the position is the expected response already (to roundoff): no lag
        return 0, 1.0
    k = int(np.argmin(rss))
    return k, (float(rss[k] / rss[0]) if rss[0] > 0.0 else 1.0)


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
        tcs = time_constants or {}
        #: per fuel actuator: the discrete first-order factor of its healthy response (1: follows at once)
        self._lag_a = {name: (1.0 - math.exp(-dt / float(tcs[name])) if tcs.get(name, 0.0) > 0.0 else 1.0)
                       for name in self._lag}
        self._lag_exp: dict[str, float] = {}
        #: Commanded moves: judgement of the lag check and the hunting blame held until this time [s].
        self.commanded_move_hold = float(config.get("commanded_move_hold", 0.0))
        self._move_until = -math.inf
        #: Why the last commanded move was noted (for messages).
        self.commanded_move_why = ""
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
        #: How each faulty actuator was found: "command", "response" or "delay".
        self.how: dict[str, str] = {}
        #: Delay check: estimated delay of each actuator found delayed [s].
        self.delays: dict[str, float] = {}
        dl = config.get("delay")
        self._delay: dict[str, float] = {}
        if dl is not None:
            self.dt = float(dt)
            tcs = time_constants or {}
            # per actuator: the discrete first-order factor of its healthy response (1: follows at once)
            self._delay = {name: (1.0 - math.exp(-dt / float(tcs[name])) if tcs.get(name, 0.0) > 0.0 else 1.0)
                           for name in dl["actuators"]}
            self.delay_window = int(round(float(dl["window"]) / dt))
            self.delay_max_k = int(round(float(dl["max_lag"]) / dt))
            self.delay_min_k = int(round(float(dl["min_lag"]) / dt))
            self.delay_max_ratio = float(dl["max_ratio"])
            self.delay_min_motion = float(dl["min_motion"])
            self.delay_every = max(1, int(round(float(dl["interval"]) / dt)))
            self.delay_confirm = int(dl["confirm"])
            size = self.delay_window + self.delay_max_k
            self._dbuf = {name: (np.full(size, np.nan), np.full(size, np.nan)) for name in self._delay}
            self._dexp: dict[str, float] = {}
            self._dn = 0
            self._dhits: dict[str, int] = {}
            #: Last judgement per actuator: (lag [s], residual ratio [-], motion [% of full scale]).
            self.delay_last: dict[str, tuple[float, float, float]] = {}

    def note_commanded_move(self, t: float, why: str) -> None:
        """The ECS commands a fast fuel move whose cause it knows, now [s] (``why``: for messages).

        Holds the lag check's judgement and the hunting blame until ``t + commanded_move_hold``
        (module docstring); call again every step while the cause lasts (a limiter load share)."""
        until = float(t) + self.commanded_move_hold
        if until > self._move_until:
            self._move_until = until
            self.commanded_move_why = str(why)

    def note_ecs_state(self, t: float, *, speed_substituted: bool, limiter_share: bool, gas_mode: bool) -> None:
        """Note the commanded moves the ECS's own state shows, once per control step.

        Parameters
        ----------
        t : float
            Engine time [s].
        speed_substituted : bool
            The governor runs on the substitute of its failed speed pickup (noted when it starts: the
            governor's fuel jumps from the failed reading's answer to the true speed's).
        limiter_share : bool
            The PMS load share carries the load while the governor sits on its fuel limiter (noted
            every step while it lasts).
        gas_mode : bool
            The fuel mode (noted when it changes: a gas trip hands the load to the diesel rack at once).
        """
        prev = getattr(self, "_ecs_prev", None)
        if prev is not None:
            if speed_substituted and not prev[0]:
                self.note_commanded_move(t, "the speed source substituted")
            if gas_mode != prev[2]:
                self.note_commanded_move(t, "the fuel mode transferred")
        if limiter_share:
            self.note_commanded_move(t, "the limiter load share engaged")
        self._ecs_prev = (bool(speed_substituted), bool(limiter_share), bool(gas_mode))

    def commanded_move(self, t: float) -> bool:
        """True while a commanded move noted by :meth:`note_commanded_move` holds the judgement at ``t`` [s]."""
        return float(t) < self._move_until

    def update_lag(self, pairs: dict[str, tuple[float, float]], t: float | None = None) -> list[tuple[str, float]]:
        """Lag check of the fuel actuators: does the position follow the changes of its expected response?

        Parameters
        ----------
        pairs : dict
            ``{name: (command, position)}`` [% of full scale], every control step.
        t : float, optional
            Engine time [s]; with it, no judgement while a commanded move holds (:meth:`commanded_move`).

        Returns
        -------
        list of (str, float)
            Newly lagging actuators and their ratio (see :class:`dftwin.control.hunting.LagMeter`).
        """
        new = []
        held = t is not None and self.commanded_move(t)
        for name, meter in self._lag.items():
            if name in self.lagging or name not in pairs:
                continue
            cmd, pos = pairs[name]
            if not (math.isfinite(cmd) and math.isfinite(pos)):
                self._lag_exp.pop(name, None)
                continue
            # the healthy actuator's response to the command: clipped to the stroke, through its own lag
            x = self._lag_exp.get(name, pos)
            x += (min(max(cmd, 0.0), 100.0) - x) * self._lag_a[name]
            self._lag_exp[name] = x
            meter.update(pos, x)
            if not held and meter.spread() > self.lag_moving:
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

    def update_delay(self, t: float, pairs: dict[str, tuple[float, float]]) -> list[tuple[str, float]]:
        """Delay check: the lag of each actuator's position behind its expected healthy response.

        Call every control step with ``{name: (command, position)}`` [% of full scale] (module docstring).

        Returns
        -------
        list of (str, float)
            Newly delayed actuators and the rms of their position's error against the expected response
            over the window [% of full scale]; the delay is in :attr:`delays` [s].
        """
        if not self._delay:
            return []
        size = self.delay_window + self.delay_max_k
        slot = self._dn % size
        self._dn += 1
        for name, a in self._delay.items():
            cmd, pos = pairs.get(name, (math.nan, math.nan))
            xb, yb = self._dbuf[name]
            if not (math.isfinite(cmd) and math.isfinite(pos)):
                self._dexp.pop(name, None)
                xb[slot] = yb[slot] = math.nan
                continue
            x = self._dexp.get(name, pos)
            x += (min(max(cmd, 0.0), 100.0) - x) * a
            self._dexp[name] = x
            xb[slot], yb[slot] = pos, x
        if self._dn < size or self._dn % self.delay_every:
            return []
        new = []
        order = np.arange(self._dn, self._dn + size) % size  # oldest first
        for name in self._delay:
            if name in self.faulty or name in self.lagging:  # one alarm per cause: already reported
                continue
            xb, yb = self._dbuf[name]
            x, y = xb[order], yb[order]
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
                self._dhits[name] = 0
                continue
            motion = float(y[self.delay_max_k:].std())
            if not motion > self.delay_min_motion:
                self._dhits[name] = 0
                self.delay_last[name] = (math.nan, 1.0, motion)
                continue
            k, ratio = best_lag(x, y, self.delay_max_k)
            self.delay_last[name] = (k * self.dt, ratio, motion)
            if k >= self.delay_min_k and ratio <= self.delay_max_ratio:
                self._dhits[name] = self._dhits.get(name, 0) + 1
            else:
                self._dhits[name] = 0
            if self._dhits[name] >= self.delay_confirm:
                err = x[self.delay_max_k:] - y[self.delay_max_k:]
                rms = float(np.sqrt(np.mean(err * err)))
                self.faulty[name] = rms
                self.how[name] = "delay"
                self.delays[name] = k * self.dt
                new.append((name, rms))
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
