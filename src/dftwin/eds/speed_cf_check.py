"""An engine speed correction factor must agree with the independent speed pickups.

The twin carries two speed pickups the FOS does not act on (the backup / overspeed pickup and
the generator frequency, :mod:`dftwin.control.speed_pickups`). They measure the shaft a hundred
times better than the DD model estimates it, so any correction factor (CF) the EDS puts on the
governor's speed reading is checked against them, before it is applied and while it is held
("a wrong correction is worse than none", issue #8). Every control step :meth:`SpeedCFCheck.observe`
takes the raw reading ``r`` and the vote ``v`` (mean of the two pickups when they agree); block means
over ``block`` s are kept for ``history`` s. The window: the last ``window`` s of blocks after the
last step of ``q = v / r`` (a fault starting, a spike: shorter than ``min_window``, the CF waits).

1. Delay first: over the step-free stretch of the reading (up to ``history / 2``), the reading
   against the vote shifted by ``tau``; a shift >= ``min_delay`` that fits 4x better than none,
   on a reading that moves, is a delayed reading.
2. Steady: one of two fault models holds over the window, each a least-squares line::

       gain      q_k = v_k / r_k            ~ a + b (t_k - t_end)
       offset    d_k = (r_k - v_k) / v_mean  ~ a + b (t_k - t_end)     (an additive drift: b != 0)
       |y_k - line_k| <= max(z sigma_b, resolution) for every block k, and |b| <= max_slope
       sigma_b = sigma_step / sqrt(n_k),  sigma_step^2 = mean((y_j - y_(j-1))^2) / 2

   ``sigma_step`` is the white noise of the model's own per-step quantity measured from its
   successive differences in the window (the pickups' and the reading's noise together; the slow
   wander of a delayed reading does not enter it).
3. The factor that makes the corrected reading the vote: a gain's ``a``; an offset's
   ``sp / (sp + a v_mean)`` at the governor's setpoint ``sp`` (the speed the governor then holds).

Verdicts: not steady (or delayed): no CF (a held one is removed); the reading is failed against the
pickups as a ``delay``, ``hunting`` (the vote swings about its mean) or ``not_following``, and the
loop runs the governor on the pickups' vote (:mod:`dftwin.uds.simulation`). Steady with the factor
within the noise of 1: the reading reads true, it is not the speed sensor: no CF, the sensor is left
out of this episode's diagnosis. Else the CF the DD model estimated must agree with the pickups'
factor in sign and within ``max(z_agree sqrt(sigma_a^2 + sigma_cf^2), agree_relative |ln a|)``; the
CF applied is then the pickups' factor, else no CF. No vote (the pickups disagree): no judgement,
the EDS's own, as without pickups.

Thresholds: ``data/eds.toml`` ``[speed_cf_check]`` (with their sources).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

SPEED = "engine_speed"
_EPS = 1e-9


@dataclass
class SpeedCFConfig:
    """``[speed_cf_check]`` of ``eds.toml`` (see the file for the sources)."""

    block: float
    window: float
    min_window: float
    history: float
    z: float
    z_agree: float
    resolution: float
    step: float
    step_noise_factor: float
    max_slope: float
    agree_relative: float
    min_delay: float
    hunting_reversals: int


def load_speed_cf_config(raw: dict | None = None) -> SpeedCFConfig:
    """The ``[speed_cf_check]`` table of the shipped ``eds.toml`` (or ``raw``), checked.

    Raises
    ------
    ValueError
        A field missing or out of its range (the message names file, field and range).
    """
    if raw is None:
        from ..tomlio import read_data_toml

        raw = read_data_toml("eds.toml", what="EDS settings file like data/eds.toml")[0].get("speed_cf_check", {})
    out = {}
    for name, typ in SpeedCFConfig.__annotations__.items():
        if name not in raw:
            raise ValueError(f"eds.toml: speed_cf_check.{name} missing")
        v = raw[name]
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
            raise ValueError(f"eds.toml: speed_cf_check.{name} = {v!r}: allowed a finite number >= 0")
        out[name] = int(v) if typ in ("int", int) else float(v)
    cfg = SpeedCFConfig(**out)
    if not (0.0 < cfg.block <= cfg.min_window <= cfg.window <= cfg.history):
        raise ValueError("eds.toml: speed_cf_check: allowed 0 < block <= min_window <= window <= history [s]")
    return cfg


@dataclass
class Verdict:
    """What the pickups say about a speed CF.

    Attributes
    ----------
    what : str
        ``"unknown"`` (no trustworthy vote: no judgement), ``"wait"`` (the reading stepped against the
        vote within ``min_window``: no CF yet), ``"failed"``,
        ``"reads_true"``, ``"mismatch"`` or ``"confirmed"``.
    ratio : float
        Vote / reading at the end of the window (the line's value) [-].
    kind : str
        Failure kind when ``"failed"``: ``delay``, ``hunting`` or ``not_following``.
    detail : str
        Why, in words (with the figures).
    delay : float
        The estimated delay [s] (``kind == "delay"``), else NaN.
    """

    what: str
    ratio: float = math.nan
    kind: str = ""
    detail: str = ""
    delay: float = math.nan


class SpeedCFCheck:
    """The speed reading against the independent pickups, one call of :meth:`observe` per control step.

    Parameters
    ----------
    config : SpeedCFConfig
        Thresholds (``eds.toml [speed_cf_check]``).
    agree : float
        The pickups' agreement tolerance [rpm] (``protection.toml [speed_pickups]``): two readings
        further apart give no vote.
    """

    def __init__(self, config: SpeedCFConfig, agree: float) -> None:
        self.cfg = config
        self.agree = float(agree)
        self._blocks: deque = deque(maxlen=int(math.ceil(config.history / config.block)) + 1)
        # sum r, sum v, n, sum dq^2, n dq, step or no vote seen, sum dd^2, no vote seen
        self._acc = [0.0, 0.0, 0, 0.0, 0, False, 0.0, False]
        self._t0: float | None = None
        self._q_prev = math.nan
        self._d_prev = math.nan
        self._dq_mean = 0.0
        self._dq_alpha = 0.02  # 1 / samples: a 1 s mean at the 20 ms control step
        self._cache: tuple[int, float, float] | None = None
        self._held_checked = -1
        self.setpoint = math.nan

    # ------------------------------------------------------------------ data
    def observe(self, t: float, reading: float, backup: float, generator: float, setpoint: float = math.nan) -> None:
        """One control step: the raw governor reading, the two independent pickups and the governor's
        speed setpoint [rpm] at ``t`` [s]."""
        self.setpoint = setpoint
        a = self._acc
        if self._t0 is None:
            self._t0 = t
        ok = (math.isfinite(reading) and reading > 0.0 and math.isfinite(backup) and math.isfinite(generator)
              and abs(backup - generator) <= self.agree)
        if ok:
            v = 0.5 * (backup + generator)
            q = v / reading
            a[0] += reading
            a[1] += v
            a[2] += 1
            dd = (reading - v) / v
            if math.isfinite(self._q_prev):
                d = q - self._q_prev
                # a jump: beyond step and beyond step_noise_factor x the ratio's own mean |step| (a noisier
                # pickup's own steps are no jump); jumps do not enter that mean
                if abs(d) > max(self.cfg.step, self.cfg.step_noise_factor * self._dq_mean):
                    a[5] = True  # a fault starting, a spike: the window starts after this block
                else:
                    a[3] += d * d
                    a[6] += (dd - self._d_prev) ** 2
                    a[4] += 1
                    self._dq_mean += self._dq_alpha * (abs(d) - self._dq_mean)
            self._q_prev = q
            self._d_prev = dd
        else:
            self._q_prev = math.nan
            a[5] = True  # no vote: the window starts afresh
            a[7] = True
        if t - self._t0 >= self.cfg.block - _EPS:
            self._blocks.append((t, a[0] / a[2] if a[2] else math.nan, a[1] / a[2] if a[2] else math.nan,
                                 a[2], a[3], a[4], bool(a[5]) or a[2] == 0, a[6], bool(a[7])))
            self._acc = [0.0, 0.0, 0, 0.0, 0, False, 0.0, False]
            self._t0 = None

    def _window(self, t_from: float | None = None, length: float | None = None):
        """Blocks of the current window: after the last step, within ``length`` s (default ``window``; and
        after ``t_from``)."""
        b = list(self._blocks)
        if not b:
            return []
        t_end = b[-1][0]
        length = self.cfg.window if length is None else length
        out = []
        for blk in reversed(b):
            if blk[6] or blk[0] <= t_end - length + _EPS or (t_from is not None and blk[0] <= t_from + _EPS):
                break
            out.append(blk)
        out.reverse()
        return out

    # ------------------------------------------------------------------ judgement
    def judge(self, factor: float = math.nan, factor_sigma: float = math.nan, t_from: float | None = None) -> Verdict:
        """What the pickups say about the total speed CF ``factor`` (NaN: only whether the ratio is steady).

        Parameters
        ----------
        factor : float
            Total correction factor proposed or in force [-].
        factor_sigma : float
            Its 1-sigma uncertainty as the EDS estimated it [-] (NaN: none).
        t_from : float, optional
            Use only blocks after this time [s].
        """
        c = self.cfg
        w = self._window(t_from)
        span = (w[-1][0] - w[0][0] + c.block) if w else 0.0
        if span < c.min_window - _EPS or len(w) < 3:
            novote = any(x[8] for x in list(self._blocks)[-int(round(c.min_window / c.block)):])
            if novote or not self._blocks:
                return Verdict("unknown", detail="no vote of the independent pickups (they disagree, or none)")
            return Verdict("wait", detail=f"{span:.1f} s since the last step of the reading against the pickups, "
                                          f"{c.min_window:g} s needed")
        r = np.array([x[1] for x in w])
        v = np.array([x[2] for x in w])
        delay, why = self._delay()
        if math.isfinite(delay):
            return Verdict("failed", ratio=float(v[-1] / r[-1]), kind="delay", detail=why, delay=delay)
        fits = self._fits(w)
        model = min(fits, key=lambda k: fits[k][0])
        if all(f[0] <= 1.0 for f in fits.values()):
            # both fit (the shaft held still over the window): the longer step-free stretch tells a gain from an
            # offset when the shaft moved in it (they differ by (1 - q) dn / n)
            stretch = self._window(length=0.5 * c.history)
            if len(stretch) > len(w):
                fs = self._fits(stretch)
                model = min(fs, key=lambda k: fs[k][6])
        vm = float(v.mean())
        score, a0, b, res, allow, sig_b, worst = fits[model]
        if not score <= 1.0:
            kind, delay, why = self._kind(v, r)
            g, o = fits["gain"], fits["offset"]
            detail = (f"the reading against the pickup vote over {span:.0f} s holds neither a steady gain (ratio off its "
                      f"line by {g[6]:.1f}x the allowed, slope {100 * g[2]:+.3f} %/s) nor a steady offset ({o[6]:.1f}x, "
                      f"slope {100 * o[2]:+.3f} %/s; slope limit {100 * c.max_slope:.2f} %/s); {why}")
            return Verdict("failed", ratio=float(v[-1] / r[-1]), kind=kind, detail=detail, delay=delay)
        # the factor that makes the corrected reading the vote: a gain's ratio at the end of the window; for an
        # offset o the ratio at the speed the governor then holds, its setpoint: sp / (sp + o)
        sp = self.setpoint if math.isfinite(self.setpoint) and self.setpoint > 0 else float(v[-1])
        a = a0 if model == "gain" else 1.0 / (1.0 + a0 * vm / sp)
        sig_a = max(float(np.sqrt(np.mean(sig_b**2) / len(w))), c.resolution / math.sqrt(len(w)))
        la = math.log(a)
        if abs(la) <= max(c.z * sig_a, c.resolution):
            return Verdict("reads_true", ratio=float(a),
                           detail=f"the reading agrees with the independent pickups over {span:.0f} s "
                                  f"(vote / reading {a:.5f})")
        if not math.isfinite(factor):
            return Verdict("confirmed", ratio=float(a), detail=f"vote / reading {a:.5f}, steady over {span:.0f} s")
        lf = math.log(factor) if factor > 0 else math.nan
        sc = factor_sigma / factor if math.isfinite(factor_sigma) and factor > 0 else 0.0
        tol = max(c.z_agree * math.hypot(sig_a, sc), c.agree_relative * abs(la))
        if math.isfinite(lf) and lf * la > 0.0 and abs(lf - la) <= tol:
            return Verdict("confirmed", ratio=float(a),
                           detail=f"CF {factor:.4f} agrees with the independent pickups (vote / reading {a:.5f}, steady "
                                  f"over {span:.0f} s, tolerance {100 * tol:.2f} %)")
        return Verdict("mismatch", ratio=float(a),
                       detail=f"CF {factor:.4f} disagrees with the independent pickups (vote / reading {a:.5f}, steady "
                              f"over {span:.0f} s, tolerance {100 * tol:.2f} %)")

    def _fits(self, w) -> dict:
        """Both fault models' line fits over the blocks ``w``: (score, a, b, residuals, allowed, sigma_b, worst)."""
        c = self.cfg
        t = np.array([x[0] for x in w])
        r = np.array([x[1] for x in w])
        v = np.array([x[2] for x in w])
        n = np.array([x[3] for x in w], float)
        ndq = sum(x[5] for x in w)
        tc = t - t[-1]
        vm = float(v.mean())
        # two fault models, each a line over the window: a gain (the ratio q = v / r steady, a drift of
        # it linear) and an offset or drift (the difference (r - v) / v_mean steady or linear)
        fits = {}
        for model, y, ss in (("gain", v / r, sum(x[4] for x in w)), ("offset", (r - v) / vm, sum(x[7] for x in w))):
            sig_step = math.sqrt(ss / (2.0 * ndq)) if ndq else 0.0
            A = np.vstack([np.ones_like(tc), tc]).T
            (a0, b0), *_ = np.linalg.lstsq(A, y, rcond=None)
            res = y - (a0 + b0 * tc)
            sig_b = sig_step / np.sqrt(n)
            allow = np.maximum(c.z * sig_b, c.resolution)
            worst = float(np.max(np.abs(res) / allow))
            fits[model] = (worst if abs(b0) <= c.max_slope else math.inf, float(a0), float(b0), res, allow, sig_b, worst)
        return fits

    def _delay(self, strict: bool = True) -> tuple[float, str]:
        """The delay [s] of the reading behind the vote, NaN when none shows.

        Over the step-free stretch of the reading (up to ``history / 2`` s), the reading against the vote
        shifted by m blocks, scaled by their mean ratio, less a straight line (a gain, an offset or a drift
        does not matter): a delay when
        one shift of at least ``min_delay`` fits at most a quarter as badly as no shift, and the reading
        moves (its range at least 10x the resolution). Not ``strict`` (naming the kind of a reading already
        found not steady): half as badly, a range of 3x the resolution."""
        c = self.cfg
        stretch = self._window(length=0.5 * c.history)  # the other half: the shifts
        blocks = [x for x in self._blocks]
        n_s = len(stretch)
        if n_s < int(round(c.min_window / c.block)) or len(blocks) < n_s + 1:
            return math.nan, ""
        hv = np.array([x[2] for x in blocks])
        rr = np.array([x[1] for x in stretch])
        vm = float(np.nanmean(rr))
        floor = c.resolution * vm
        gain = 0.25 if strict else 0.5
        if not np.ptp(rr) > (10.0 if strict else 3.0) * floor:
            return math.nan, ""  # the reading holds still: nothing to align
        N = len(blocks)
        costs = []
        # misfit of rr - k vv after a straight line is taken out (an offset, or a drift, of the reading is
        # no delay; k: their mean ratio, a gain)
        x = np.arange(n_s, dtype=float)
        X = np.vstack([np.ones_like(x), x - x.mean()]).T
        P = np.eye(n_s) - X @ np.linalg.pinv(X)
        for m in range(0, N - n_s + 1):
            vv = hv[N - n_s - m:N - m]
            if not np.all(np.isfinite(vv)):
                break
            k = float(np.mean(rr)) / float(np.mean(vv))
            e = P @ (rr - k * vv)
            costs.append(float(np.sqrt(np.mean(e * e))))
        if len(costs) < 2:
            return math.nan, ""
        m_best = int(np.argmin(costs))
        best = costs[m_best]
        tau = m_best * c.block
        if tau >= c.min_delay - _EPS and best <= gain * costs[0] and best <= gain * np.ptp(rr):
            return tau, (f"the reading is the shaft speed {tau:.1f} s late over {n_s * c.block:.0f} s (rms misfit "
                         f"{best:.2f} rpm against {costs[0]:.2f} rpm undelayed, reading range {np.ptp(rr):.2f} rpm): "
                         "a delayed reading")
        return math.nan, ""

    def _kind(self, v: np.ndarray, r: np.ndarray) -> tuple[str, float, str]:
        """The failure kind that fits a reading that does not hold a steady ratio to the vote."""
        c = self.cfg
        delay, why = self._delay(strict=False)
        if math.isfinite(delay):
            return "delay", delay, why
        dv = v - v.mean()
        big = np.abs(dv) > max(3.0 * float(np.std(np.diff(v))) / math.sqrt(2.0), 1e-9)
        signs = np.sign(dv[big])
        rev = int(np.count_nonzero(np.diff(signs) != 0)) if signs.size > 1 else 0
        if rev >= c.hunting_reversals:
            return "hunting", math.nan, f"the shaft speed swings about its mean ({rev} reversals): the governor hunts on the reading"
        return "not_following", math.nan, (f"the reading moved {np.ptp(r):.2f} rpm while the shaft moved {np.ptp(v):.2f} rpm: "
                                           "it does not follow the shaft")

    def held_due(self) -> bool:
        """True once per new block (the held factor is re-checked at the block rate)."""
        n = len(self._blocks) and self._blocks[-1][0]
        if n == self._held_checked:
            return False
        self._held_checked = n
        return True


# ---------------------------------------------------------------------- the EDS side
def vet_speed_cf(eds, t: float, cf: float, sigma: float, events) -> float | None:
    """The CF increment to apply to the engine speed reading, or None (no CF now).

    Called by :meth:`dftwin.eds.EngineDiagnostics._apply` for ``engine_speed`` when the loop gave
    the EDS a :class:`SpeedCFCheck` (``eds.speed_cf_check``). ``cf`` is the increment the EDS
    estimated (the total is the factor in force times it), ``sigma`` its 1-sigma [-].
    """
    check: SpeedCFCheck = eds.speed_cf_check
    old = eds.correction_factors.get(SPEED, 1.0)
    total = old * cf
    v = check.judge(total, sigma * old if math.isfinite(sigma) else math.nan)
    if v.what == "unknown":
        return cf  # no trustworthy vote (the pickups disagree): the EDS's own judgement, as without pickups
    if v.what == "wait":
        return None  # the reading stepped against the pickups a moment ago: the CF waits for a steady window
    if v.what == "failed":
        speed_failed(eds, t, v, events)
        return None
    ep = eds._ep
    if v.what == "reads_true":
        if SPEED not in ep.excluded:
            ep.excluded.add(SPEED)
            eds._emit(events, t, "UDS", "notice", SPEED, "warning",
                      f"{eds._label(SPEED)}: no correction factor ({total:.4f} proposed): {v.detail}; not the speed "
                      "sensor, left out of this episode's diagnosis", message=True)
        return None
    if v.what == "mismatch":
        note = f"speed_cf_mismatch:{round(total, 3)}"
        if note not in ep.notices:
            ep.notices.add(note)
            eds._emit(events, t, "UDS", "notice", SPEED, "warning",
                      f"{eds._label(SPEED)}: no correction factor: {v.detail}", message=True)
        return None
    return v.ratio / old  # confirmed: the corrected reading is the pickups' vote over the window


def recheck_held_speed_cf(eds, t: float, events) -> None:
    """While a CF is held on the engine speed: the ratio must stay steady (else the CF goes, the reading fails);
    a raw reading that agrees with the pickups again has its factor withdrawn."""
    check: SpeedCFCheck = eds.speed_cf_check
    if not check.held_due():
        return
    total = eds.correction_factors.get(SPEED, 1.0)
    v = check.judge(total)
    if v.what == "failed":
        speed_failed(eds, t, v, events)
    elif v.what == "reads_true":
        # the raw reading agrees with the pickups again (an intermittent fault ended): the factor makes it wrong
        eds._withdraw(t, SPEED, f"{v.detail}, while the factor {total:.4f} is in force", events)


def speed_failed(eds, t: float, v: Verdict, events) -> None:
    """The speed reading contradicted by the pickups: CF removed, one sensor_failure, the loop told."""
    eds._drop_cf(t, SPEED, f"{v.kind}: {v.detail}")
    ep = eds._ep
    ep.excluded.add(SPEED)
    if eds.speed_vote_failure is not None:
        return
    eds.speed_vote_failure = {"time": t, "kind": v.kind, "detail": v.detail, "delay": v.delay}
    what = f"{v.delay:.1f} s delay" if v.kind == "delay" else v.kind.replace("_", " ")
    eds.detections.append({"time": t, "signal": SPEED, "classification": "sensor_failure", "kind": v.kind,
                           "deviation": math.nan, "value": v.delay, "source": "EDS (independent speed pickups)",
                           "episode": id(ep)})
    eds._emit(events, t, "EDS", "sensor_failure", SPEED, "alarm",
              f"{eds._label(SPEED)}: sensor failure against the independent speed pickups ({what}): {v.detail}; no "
              f"correction factor; the governor runs on the pickups' vote; {eds.knowledge.maintenance(SPEED)}",
              message=True, classification="sensor_failure", failure=v.kind)
