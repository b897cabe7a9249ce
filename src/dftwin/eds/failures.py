"""Sensor and actuator failure detection (paper Fig. 5, extended).

Sensor failures (classification ``"sensor_failure"``), checked every cycle on
the raw reading of every signal of the parameter axis:

* ``missing`` / ``nan``: the reading is absent or not finite;
* ``out_of_range``: outside the transmitter range of ``data/signals.toml``
  (a 4-20 mA wire break reads below the range);
* ``rate``: ``|change|`` over one cycle above ``max_rate dt`` plus what the
  transmitter noise alone can move it (``rate_noise_z`` x sqrt 2 x its 1-sigma
  class noise, ``[residuals.noise]``). A sensing element with a first-order
  lag of time constant tau (``data/sensor_dynamics.toml``: the thermocouples)
  reads ``y`` with ``dy/dt = (x - y) / tau``; while true value and reading are
  both in the transmitter range, ``|x - y| <= span``, so the fastest change a
  healthy lagged sensor can show is ``span / tau``: its ``max_rate``. Other
  signals: ``[failure.max_rate]`` or ``default_max_rate_span`` x span;
* ``frozen``: exactly constant for ``frozen_window`` s while the DD reference
  was away by more than ``frozen_reference_change`` (relative) from its value
  at the start of the constant period (so a dead time shorter than the window
  is not frozen), or exactly constant for ``frozen_window`` s after the sensor
  has shown noise. "Shown
  noise": in some window of ``frozen_window`` s the reading changed in at
  least half of the cycles and at least ``noise_flip_fraction`` of its
  consecutive differences changed sign (white noise flips 2/3 of the time;
  steps below 1e-9 of the span are float jitter, not noise); a noise-free simulated sensor
  converging to its steady value changes monotonically and never qualifies,
  so it is never called frozen when it settles to a constant. Constant values
  at an actuator stop (``[failure.saturation]``) are not frozen.

A failure clears after the reading has been good for ``hold`` s.

Actuator faults (classification ``"actuator_fault"``): the actual position
differs from the command by more than a threshold for longer than the
actuator's normal response time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..faults.sensor_dynamics import sensor_time_constants
from ..signals import SIGNALS
from .config import EdsConfig

OK, MISSING, NAN, OUT_OF_RANGE, RATE, FROZEN = 0, 1, 2, 3, 4, 5
#: Failure kind names by code.
FAILURE_KINDS = ("ok", "missing", "nan", "out_of_range", "rate", "frozen")
#: Words for messages.
FAILURE_WORDS = ("ok", "missing", "not a number", "out of the transmitter range (wire break?)",
                 "implausible rate of change", "frozen (constant)")

#: Smallest relative step counted as a change of sign of the differences (float jitter is not noise).
_MIN_STEP = 1e-9
#: Longest stretch of cycles whose changes are kept for the sign-flip count (memory, not a result).
_CHUNK = 64


class SensorFailureDetector:
    """Per-cycle sensor failure checks over a parameter axis.

    Parameters
    ----------
    names : sequence of str
        The parameter axis.
    cfg : EdsConfig
        Thresholds.
    """

    def __init__(self, names, cfg: EdsConfig) -> None:
        self.names = tuple(names)
        n = len(self.names)
        lo = np.full(n, -np.inf)
        hi = np.full(n, np.inf)
        rate = np.full(n, np.inf)
        sat_lo = np.full(n, np.nan)
        sat_hi = np.full(n, np.nan)
        sensor = np.zeros(n, bool)
        tau = sensor_time_constants()
        fr = cfg.raw.get("failure", {})
        noise = cfg.raw.get("residuals", {}).get("noise", {})
        z = float(fr.get("rate_noise_z", 0.0))
        #: What the transmitter noise alone moves a reading in one cycle (z x sqrt 2 x class) [signal unit].
        self.rate_noise_step = np.array([z * math.sqrt(2.0) * float(noise.get(nm, 0.0)) for nm in self.names])
        for i, name in enumerate(self.names):
            sig = SIGNALS.get(name)
            if sig is not None and sig.sensor:
                sensor[i] = True
                if sig.range is not None:
                    lo[i], hi[i] = sig.range
                    rate[i] = cfg.default_max_rate_span * (sig.range[1] - sig.range[0])
                    if name in tau:  # a lagged sensing element: at most span / tau
                        rate[i] = (sig.range[1] - sig.range[0]) / tau[name]
            if name in cfg.max_rate:
                rate[i] = cfg.max_rate[name]
            if name in cfg.saturation:
                sat_lo[i], sat_hi[i] = cfg.saturation[name]
        self.sensor, self.lo, self.hi, self.max_rate = sensor, lo, hi, rate
        self.sat_lo, self.sat_hi = sat_lo, sat_hi
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        #: Smallest step counted as a change (float jitter of a converged simulation is not noise).
        self.min_step = _MIN_STEP * span
        self.frozen_cycles = max(2, round(cfg.frozen_window / cfg.cycle))
        self.ref_change = cfg.frozen_reference_change
        self.flip_fraction = cfg.noise_flip_fraction
        self.hold = cfg.failure_hold
        resp = set(fr.get("load_responsive", ()))
        self.responsive = np.array([nm in resp for nm in self.names])
        self.responsive_any = bool(self.responsive.any())
        self.response_time = float(fr.get("load_response_time", 2.0))
        self.last_t = math.nan
        #: Per sensor the last change beyond ``min_step`` before the current noise block (sign flips).
        self.last_diff = np.zeros(n)
        self._count = 0
        #: True once the sensor has shown noise (then a constant reading is frozen).
        self.noisy = np.zeros(n, bool)
        self._const_n = np.zeros(n)
        self.ref0 = np.full(n, np.nan)
        self._moved_n = np.zeros(n)
        self._moved_any = False
        #: Current failure code per parameter (0 = none).
        self.failed = np.zeros(n, np.int8)
        self.last_bad = np.full(n, -np.inf)
        self._none = np.zeros(0, dtype=np.intp)
        # precomputed for the per-cycle path
        with np.errstate(all="ignore"):
            self._mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
            self._half = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (hi - lo), np.inf)
        self._one_sided = bool(np.any(np.isfinite(lo) ^ np.isfinite(hi)))  # then the plain comparison
        self._rate_dt = math.nan  # (the plain checks of tests/test_eds_fastpath_equivalence.py keep their limits here)
        self._rate_thr = rate
        self._any_failed = False
        self._responsive_idx = [int(i) for i in np.flatnonzero(self.responsive)]
        # per-cycle constants, recomputed when the caller passes another array (the EDS passes the same
        # reference and checkable arrays while the conditions and the mode hold; it never writes into them)
        self._ref_obj: np.ndarray | None = None
        self._ref_tol = np.zeros(n)
        self._ck_obj: np.ndarray | None = None
        self._ck_mask = np.zeros(n, bool)
        # the per-cycle tests in one pass over a (3, n) stack: row 0 the reading less the range midpoint
        # (out of range: |.| > half span), row 1 its change since the last cycle (rate: |.| > max_rate dt +
        # noise step), row 2 the change again (moved: |.| > 0, the test of a healthy noisy reading); the
        # healthy noisy cycle is one comparison of the flags' bytes with the pattern of rows 0, 1 all False
        # and row 2 all True. The rows of a noise block (frozen_cycles) are kept for the sign-flip count at its end
        self._offs = np.vstack((self._mid, np.full(n, np.nan), np.full(n, np.nan)))
        self.last = self._offs[1]  # the last reading (a view: written in place every cycle)
        self._offs_tail = self._offs[1:]  # (rows 1 and 2: a view)
        self._lim_norate = np.vstack((np.full(n, np.inf) if self._one_sided else self._half, np.full(n, np.inf),
                                      np.zeros(n)))
        self._lim_of_dt: dict[float, np.ndarray] = {}  # cycle time -> its (3, n) limits (update)
        # the flags of a healthy cycle: rows 0, 1 all False, row 2 where the last cycle not quiet saw a move
        self._expect_flags = np.vstack((np.zeros((2, n), bool), np.ones(n, bool))).tobytes()
        self._no_flags = bytes(2 * n)
        # (the changes are kept in chunks of at most _CHUNK cycles: a frozen window of days, as the
        # log path sets to turn the test off, must not allocate its whole length)
        self._chunk = np.zeros((min(self.frozen_cycles, _CHUNK), 3, n))
        self._ci = 0  # rows of the chunk filled
        self._chunk_n = self._chunk.shape[0]
        self._chunk_rows = [(r, r[1]) for r in self._chunk]  # (row, its change row) views of each chunk row
        self._flips = np.zeros(n, dtype=np.int64)  # sign reversals and changes of the block so far
        self._steps = np.zeros(n, dtype=np.int64)
        # Quiet cycles: the same readings as the last cycle stayed exactly constant, the reference and the
        # checkable mask are the same objects, and none of the constant readings can become frozen (none is
        # load-responsive; a checkable sensor among them has neither shown noise nor seen its reference
        # move away; a noise block's end is never quiet): then the constant-stretch counters only count on, the
        # reference at the stretch starts and the moved mask stay, nothing is frozen. The counting is
        # deferred (``_pending`` cycles, added when a cycle is not quiet or the counters are read).
        self._moved_stale = False   # moved_n written after its last count (the load-responsive rule)
        self._same_prev = np.zeros(n, bool)
        self._moved_prev = np.zeros(n, bool)
        self._ref_prev: np.ndarray | None = None
        self._ck_prev: np.ndarray | None = None
        self._quiet_ok = False
        self._pending = 0
        self._rows = np.arange(self._chunk.shape[0])[:, None]
        self._cols = np.arange(n)

    def update(self, t: float, v: np.ndarray, nonfinite_code: np.ndarray | None, ref: np.ndarray,
               checkable: np.ndarray, skip_rate: bool = False, demand_since: float = math.nan) -> np.ndarray:
        """Check one cycle; return the indices whose failure state changed.

        Call inside ``np.errstate(all="ignore")`` (NaN and inf are expected).

        Parameters
        ----------
        t : float
            Engine time [s].
        v : ndarray
            Raw readings (NaN for missing or not finite).
        nonfinite_code : ndarray of int8 or None
            MISSING / NAN per parameter where the reading was not finite (None: all finite).
        ref : ndarray
            DD reference of each parameter (NaN where none).
        checkable : ndarray of bool
            Where the frozen test applies (parameters active in the mode: an
            inactive one is a constant of the mode).
        skip_rate : bool
            Skip the rate check this cycle (the EDS just stepped a correction factor).
        demand_since : float
            Engine time of the last demanded-load change [s]. A load-responsive sensor
            (``load_responsive``: a real engine speed pickup dips on every load step) whose
            reading was exactly constant across that change and for ``load_response_time`` s
            after it is frozen, also when it never showed noise.
        """
        w, diff = self._chunk_rows[self._ci]
        np.subtract(v, self._offs, out=w)  # (v - midpoint, v - last reading, v - last reading)
        dt = t - self.last_t
        rate_on = not skip_rate and dt > 0.0
        if rate_on:
            # the limits of the cycle time dt (a loop's clock gives a few distinct float steps: kept per step)
            lim = self._lim_of_dt.get(dt)
            if lim is None:
                if len(self._lim_of_dt) >= 32:
                    self._lim_of_dt.clear()
                lim = self._lim_norate.copy()
                lim[1] = self.max_rate * dt + self.rate_noise_step
                self._lim_of_dt[dt] = lim
        else:
            lim = self._lim_norate
        flag = np.abs(w) > lim  # NaN: False
        if nonfinite_code is None and flag.tobytes() == self._expect_flags:
            # in range, no implausible rate, the same readings moved as in the last cycle not quiet (a NaN
            # change reads as not moved: the last reading was NaN only where that cycle's had moved)
            n_flag = 0
            same = self._same_prev  # (the same values; read only)
            quiet = self._quiet_ok and ref is self._ref_prev and checkable is self._ck_prev
        else:
            n_flag = np.count_nonzero(flag[:2])
            # frozen: count of cycles the reading stayed exactly the same
            same = diff == 0.0
            quiet = (self._quiet_ok and ref is self._ref_prev and checkable is self._ck_prev
                     and not np.count_nonzero(same ^ self._same_prev))
        oor1 = None
        if self._one_sided:
            oor1 = (v < self.lo) | (v > self.hi)
            n_flag += np.count_nonzero(oor1)
        # noise: fraction of sign reversals of the differences, judged every frozen window
        self._count += 1
        self._ci += 1
        if self._ci == self._chunk_n or self._count >= self.frozen_cycles:
            self._count_flips()
        if self._count >= self.frozen_cycles:
            self._noise_block()
            self._count = 0
            quiet = False  # (the noise judgement may have changed)
        np.copyto(self._offs_tail, v)  # (the last reading, rows 1 and 2)
        self.last_t = t
        if quiet:
            self._pending += 1
            frozen = None
        else:
            frozen = self._constant_readings(t, dt, v, same, ref, checkable, demand_since)
            if frozen is not None:
                n_flag += np.count_nonzero(frozen)
        if nonfinite_code is None and not self._any_failed and not n_flag:
            return self._none  # the healthy fast path: nothing failed, nothing failing
        oor = flag[0] if oor1 is None else flag[0] | oor1
        rate = flag[1] if rate_on else None
        if frozen is None:
            frozen = np.zeros(v.shape, bool)
        bad = np.where(frozen, FROZEN, 0)
        if rate is not None:
            bad = np.where(rate, RATE, bad)
        bad = np.where(oor, OUT_OF_RANGE, bad)
        if nonfinite_code is not None:
            bad = np.where(nonfinite_code > 0, nonfinite_code, bad)
        isbad = bad > 0
        if not np.count_nonzero(isbad) and not self._any_failed:
            return self._none
        new = np.where(isbad, bad, np.where(t - self.last_bad >= self.hold - 1e-9, 0, self.failed)).astype(np.int8)
        self.last_bad = np.where(isbad, t, self.last_bad)
        changed = np.flatnonzero(new != self.failed)
        self.failed = new
        self._any_failed = bool(np.count_nonzero(new))
        return changed

    @property
    def const_n(self) -> np.ndarray:
        """Per parameter the number of cycles its reading has stayed exactly the same."""
        self._catch_up()
        return self._const_n

    @const_n.setter
    def const_n(self, value) -> None:
        self._catch_up()
        self._const_n = value

    @property
    def moved_n(self) -> np.ndarray:
        """Per parameter the cycles it stayed constant while its reference was away from the stretch start."""
        self._catch_up()
        return self._moved_n

    @moved_n.setter
    def moved_n(self, value) -> None:
        self._catch_up()
        self._moved_n = value

    def _catch_up(self) -> None:
        """Add the deferred counting of the quiet cycles to the constant-stretch counters."""
        j = self._pending
        if j:
            self._pending = 0
            self._const_n = self._const_n + j * self._same_prev
            self._moved_n = self._moved_n + j * self._moved_prev

    def _constant_readings(self, t, dt, v, same, ref, checkable, demand_since):
        """The frozen tests of a cycle that is not quiet; the frozen mask (None: nothing can be frozen)."""
        self._catch_up()
        n_same = np.count_nonzero(same)
        self._const_n = (self._const_n + 1.0) * same
        # the reference at the start of a constant stretch (every reading moved: this cycle's)
        self.ref0 = np.where(same, self.ref0, ref) if n_same else ref
        # cycles the reading stayed constant while the reference was away from its value at the start
        moved = None
        if n_same:  # (const_n >= 1 exactly where the reading stayed the same this cycle)
            if ref is not self._ref_obj:
                self._ref_obj, self._ref_tol = ref, self.ref_change * np.abs(ref)
            moved = same & (np.abs(ref - self.ref0) > self._ref_tol)
            self._moved_n = (self._moved_n + 1.0) * moved
            self._moved_any = bool(np.count_nonzero(self._moved_n))
        elif self._moved_any:
            self._moved_n[:] = 0.0
            self._moved_any = False
        elif self._moved_stale:
            self._moved_any = bool(np.count_nonzero(self._moved_n))
        self._moved_stale = False
        if checkable is not self._ck_obj:
            self._ck_obj, self._ck_mask = checkable, self.sensor & (checkable | self.responsive)
        frozen = self._const_n >= self.frozen_cycles - 1
        if math.isfinite(demand_since) and self.responsive_any:
            # the load-responsive sensors (engine speed): a few, in Python scalars
            since = t - demand_since
            if since >= self.response_time:
                for i in self._responsive_idx:
                    if self._const_n[i] * max(0.0, dt) > since + 1e-9:
                        frozen[i] = True
                        self._moved_n[i] = self.frozen_cycles
                        self._moved_stale = True
        if np.count_nonzero(frozen):  # (the masks one after the other: a constant inactive parameter stops at the first)
            frozen &= self._ck_mask
            if np.count_nonzero(frozen):
                frozen &= self.noisy | (self._moved_n >= self.frozen_cycles)
                frozen &= ~((v == self.sat_lo) | (v == self.sat_hi))
        # may the next cycles be quiet (see __init__)
        self._same_prev = same
        self._expect_flags = self._no_flags + (~same).tobytes()
        self._moved_prev = moved_mask = moved if moved is not None else np.zeros(same.shape, bool)
        self._ref_prev, self._ck_prev = ref, checkable
        # (a constant checkable sensor that never showed noise and whose reference has not moved stays
        # unfrozen while it stays constant; the load-responsive rule depends on the time: never quiet)
        self._quiet_ok = (not self._moved_stale and self.response_time >= 0.0 and (n_same > 0 or not self._moved_any)
                          and not np.count_nonzero(same & (self.responsive | (self._ck_mask & (self.noisy | moved_mask)))))
        return frozen

    def _count_flips(self) -> None:
        """Add the changes and sign reversals of the chunk's rows to the block's counts.

        A change is one by more than ``min_step``; it reverses the sign when its product with the
        last change before it (also from an earlier chunk or block) is negative."""
        m = self._ci
        self._ci = 0
        d = self._chunk[:m, 1, :]  # the changes, in time order
        step = np.abs(d) > self.min_step
        last_step = np.maximum.accumulate(np.where(step, self._rows[:m], -1), axis=0)  # latest step row <= k
        prev = np.empty_like(last_step)
        prev[0] = -1
        prev[1:] = last_step[:-1]
        before = np.where(prev >= 0, d[np.maximum(prev, 0), self._cols], self.last_diff)
        self._flips += np.count_nonzero((d * before < 0.0) & step, axis=0)
        self._steps += np.count_nonzero(step, axis=0)
        self.last_diff = np.where(last_step[-1] >= 0, d[np.maximum(last_step[-1], 0), self._cols], self.last_diff)

    def _noise_block(self) -> None:
        """End of a noise block (``frozen_cycles`` cycles): which sensors have shown noise.

        A sensor has when its reading changed in at least half of the block's cycles and at least
        ``noise_flip_fraction`` of those changes reversed the sign (:meth:`_count_flips`)."""
        flips, steps = self._flips, self._steps
        #: The last block's count of sign reversals and of changes per sensor.
        self.block_counts = (flips, steps)
        self.noisy |= (steps >= 0.5 * self.frozen_cycles) & (flips >= self.flip_fraction * steps)
        self._flips = np.zeros_like(flips)
        self._steps = np.zeros_like(steps)


class ActuatorMonitor:
    """Command-following check of the actuators (fuel rack, EWG, GVU valve)."""

    def __init__(self, cfg: EdsConfig) -> None:
        self.cfg = cfg
        self.since: dict[str, float] = {}     # error beyond threshold since
        self.good_since: dict[str, float] = {}
        self.faulty: dict[str, float] = {}    # name -> error at detection
        self._limits: dict = {}               # name -> (threshold, response time), from cfg (per-cycle lookups)

    def update(self, t: float, actuators: Mapping, imposed: Mapping[str, float]) -> list[tuple[str, bool, float]]:
        """Check one cycle; return ``(name, now_faulty, error)`` for every change of state."""
        out = []
        if not actuators:
            return out
        limits = self._limits
        since, faulty = self.since, self.faulty
        for name, pair in actuators.items():
            try:
                cmd, act = float(pair[0]), float(pair[1])
            except (TypeError, ValueError, IndexError, KeyError):
                continue
            if imposed and name in imposed:
                cmd = float(imposed[name])
            lim = limits.get(name)
            if lim is None:
                lim = limits[name] = self.cfg.actuator_overrides.get(
                    name, (self.cfg.actuator_threshold, self.cfg.actuator_response_time))
            thr, resp = lim
            err = act - cmd
            if abs(err) <= thr and name not in since and name not in faulty:
                continue  # following its command (both finite: a NaN or inf gives no such err), nothing pending
            if not (math.isfinite(cmd) and math.isfinite(act)):
                continue
            if abs(err) > thr:
                self.good_since.pop(name, None)
                s = self.since.setdefault(name, t)
                if name not in self.faulty and t - s > resp - 1e-9:
                    self.faulty[name] = err
                    out.append((name, True, err))
            else:
                self.since.pop(name, None)
                if name in self.faulty:
                    g = self.good_since.setdefault(name, t)
                    if t - g >= self.cfg.actuator_hold - 1e-9:
                        del self.faulty[name]
                        self.good_since.pop(name, None)
                        out.append((name, False, err))
        return out
