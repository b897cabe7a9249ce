"""A PID block with output limits and anti-windup (conditional integration).

Works on a batch (numpy arrays, :data:`dftwin.engine.xp.NUMPY`) or on one loop
(Python floats, :data:`dftwin.engine.xp.SCALAR`).
"""

from __future__ import annotations

import numpy as np

from ..engine.xp import NUMPY, SCALAR


def _as(xp, value, batch):
    if xp.scalar:
        return float(np.asarray(value, dtype=float).ravel()[0])
    return np.array(np.broadcast_to(np.asarray(value, dtype=float), (batch,)), dtype=float)


class PID:
    """Discrete PID controller ``u = kp e + I + kd de/dt``, ``dI/dt = ki e``.

    The integrator stops when the output is saturated and the error would push
    it further out (conditional integration) and is clamped to the output range.

    Parameters
    ----------
    kp, ki, kd : float
        Gains [output unit per error unit, per s, times s].
    low, high : float or array_like
        Output limits [output unit].
    batch : int
        Number of independent loops (ignored for the scalar namespace).
    derivative_filter : float
        Time constant of the first-order derivative filter [s].
    xp : namespace
        ``NUMPY`` (arrays over the batch) or ``SCALAR`` (floats).
    """

    def __init__(self, kp, ki, kd, low, high, batch: int, derivative_filter: float = 0.1, xp=NUMPY) -> None:
        self.xp = xp
        self.batch = batch
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.low, self.high = _as(xp, low, batch), _as(xp, high, batch)
        self.integral = _as(xp, 0.0, batch)
        self.d_state = _as(xp, 0.0, batch)
        self.prev_error = _as(xp, 0.0, batch)
        self.tf = derivative_filter
        self._primed = False

    def reset(self, integral, error=None) -> None:
        """Set the integrator (bumpless start) [output unit] and the last error."""
        self.integral = _as(self.xp, integral, self.batch)
        if error is not None:
            self.prev_error = _as(self.xp, error, self.batch)
            self._primed = True

    def select(self, index) -> None:
        """Keep the loops ``index`` of the batch (array namespace only): every state follows."""
        index = np.asarray(index, dtype=int)
        for name in ("integral", "d_state", "prev_error", "low", "high"):
            v = getattr(self, name)
            if isinstance(v, np.ndarray) and v.shape == (self.batch,):
                setattr(self, name, v[index])
        self.batch = len(index)

    def update(self, error, dt: float, high=None, low=None):
        """Advance one step of ``dt`` [s] with ``error``; return the output."""
        xp = self.xp
        hi = self.high if high is None else high
        lo = self.low if low is None else low
        if not self._primed:
            self.prev_error = error
            self._primed = True
        raw_d = (error - self.prev_error) / dt
        self.d_state = self.d_state + dt / (self.tf + dt) * (raw_d - self.d_state)
        self.prev_error = error
        p_d = self.kp * error + self.kd * self.d_state
        trial = self.integral + self.ki * error * dt
        u_trial = p_d + trial
        drive = error * self.ki
        wind_up = ((u_trial > hi) & (drive > 0)) | ((u_trial < lo) & (drive < 0))
        if xp.scalar:  # one loop on floats: the where / clip of the namespace, written out
            i = self.integral if wind_up else trial
            i = lo if i < lo else hi if i > hi else i
            self.integral = i
            u = p_d + i
            return lo if u < lo else hi if u > hi else u
        self.integral = xp.clip(xp.where(wind_up, self.integral, trial), lo, hi)
        return xp.clip(p_d + self.integral, lo, hi)


__all__ = ["PID", "NUMPY", "SCALAR"]
