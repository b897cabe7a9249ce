"""The DD reference's error in the scavenge-onset band as a measured low-rank covariance.

Where valve-overlap scavenging starts (diesel ~16-23 %, gas ~21-27 % load; docs/ddmodel.md
"Low load") the twin's settled state is not unique, and the reference misses it by up to 1-3 %
in the air path (air flow, lambda, T/C speed, turbine temperatures and pressure, EWG opening).
The shipped model's error table treats each of those parameters as independent with its largest
held-out error as 1 sigma (:func:`dftwin.ddmodel.conditions.error_band`): the band then hides any
sensor bias of those parameters below 5-7x that figure (a +3 % turbine outlet temperature offset
at 22.9 % diesel load was not detected, campaign C2026-0932).

The error is not independent per parameter: it is one or two *patterns* (more or less air blown
through the cylinders moves air flow, lambda and T/C speed up and the exhaust temperatures down,
together). Measured on the twin against the shipped model (:func:`measure`: 0.125 % load steps
over the band, random Table 2 conditions, settled to the DoE's criterion and averaged as the DoE
does), two directions carry 99.5 % (diesel) and 99.3 % (gas) of the error energy. The covariance
used in the band is therefore

``Sigma_onset = V diag(a^2) V^T + diag(r^2)``

with ``V`` the two measured directions, ``a`` the largest amplitude along each seen (as 1 sigma,
the convention of the onset band in :mod:`dftwin.ddmodel.conditions`) and ``r`` the largest
per-parameter error left after removing them (as 1 sigma). A healthy engine moves along ``V``,
which costs little; a single-sensor bias is mostly across ``V`` and is judged against ``r``.
Held-out check (an independent draw of the same size): healthy J at most 3.9 (diesel) and 1.8
(gas) with this covariance, 14.2 and 6.5 with the per-parameter band; a 2 % turbine outlet
temperature bias J 155 (diesel) instead of 4.

The figures are data (``data/eds.toml [low_load.onset.<mode>]``), measured on one DD model (its
``created`` stamp is stored): for another model the EDS falls back to the per-parameter band.
Re-measure with ``python -m dftwin.eds.low_load``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import DataFileError

#: Mode names of the onset tables.
_MODES = {1: "diesel", 2: "gas"}


class OnsetCovariance:
    """Measured covariance of the reference's error in one mode's scavenge-onset band.

    Parameters
    ----------
    names : sequence of str
        The parameters concerned.
    directions : array_like
        (k, len(names)) unit directions of the error [-].
    amplitude : sequence of float
        Largest error amplitude along each direction, taken as 1 sigma [fraction].
    residual : sequence of float
        Largest per-parameter error left across the directions, taken as 1 sigma [fraction].
    band : (float, float)
        Load band [%] where it applies.
    """

    def __init__(self, names: Sequence[str], directions, amplitude, residual, band) -> None:
        self.names = tuple(names)
        v = np.asarray(directions, float)
        a = np.asarray(amplitude, float)
        r = np.asarray(residual, float)
        if v.ndim != 2 or v.shape[1] != len(self.names) or a.shape != (v.shape[0],) or r.shape != (len(self.names),):
            raise ValueError("onset covariance: shapes of directions, amplitude, residual do not match the names")
        if not (np.isfinite(v).all() and np.isfinite(a).all() and np.isfinite(r).all()) or np.any(a < 0) or np.any(r <= 0):
            raise ValueError("onset covariance: values must be finite, amplitudes >= 0, residuals > 0")
        self.band = (float(band[0]), float(band[1]))
        self.matrix = v.T @ np.diag(a**2) @ v + np.diag(r**2)

    def applies(self, load: float) -> bool:
        """True when ``load`` [%] is inside the band."""
        return self.band[0] <= float(load) <= self.band[1]

    def sub(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Positions in ``names`` of the parameters concerned and their covariance block [-^2].

        Marginalising a Gaussian is taking its block: parameters not in ``names`` (inactive, failed)
        drop out."""
        pos, idx = [], []
        for i, n in enumerate(names):
            if n in self.names:
                pos.append(i)
                idx.append(self.names.index(n))
        idx_a = np.asarray(idx, int)
        return np.asarray(pos, int), self.matrix[np.ix_(idx_a, idx_a)]


def model_onset_bands(model) -> dict[int, tuple[float, float, tuple[str, ...]]]:
    """Per mode code: the model's scavenge-onset load band [%] and its excluded parameters."""
    held = getattr(model, "heldout", None) or {}
    out = {}
    for code, name in _MODES.items():
        on = held.get("_low_load", {}).get("scavenge_onset", {}).get(name)
        try:
            lo, hi = (float(v) for v in on["load_band"])
            out[code] = (lo, hi, tuple(sorted(on.get("excluded", {}))))
        except (KeyError, TypeError, ValueError):
            continue
    return out


def load_onset_covariances(raw: Mapping, model, where: str = "data/eds.toml") -> dict[int, OnsetCovariance]:
    """The ``[low_load.onset.<mode>]`` tables of the settings that belong to ``model``.

    A table applies when its ``model_created`` equals the model's ``created`` stamp and its
    parameters are the model's onset-band parameters of that mode; otherwise (another model, or
    a model without an onset band) it is skipped and the per-parameter band stays.

    Raises
    ------
    DataFileError
        A table with missing or malformed fields.
    """
    tabs = raw.get("low_load", {}).get("onset", {}) if isinstance(raw.get("low_load", {}), Mapping) else {}
    bands = model_onset_bands(model)
    created = str(getattr(model, "created", ""))
    out = {}
    for code, name in _MODES.items():
        t = tabs.get(name)
        if t is None or code not in bands:
            continue
        w = f"{where} [low_load.onset.{name}]"
        try:
            oc = OnsetCovariance(t["parameters"], t["directions"], t["amplitude_max"], t["residual_max"], bands[code][:2])
            stamp = str(t["model_created"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DataFileError(f"{w}: {exc}; allowed: parameters, directions, amplitude_max, residual_max, "
                                "model_created as written by python -m dftwin.eds.low_load") from None
        if stamp != created or tuple(sorted(oc.names)) != bands[code][2]:
            continue
        out[code] = oc
    return out


def onset_terms(onsets: Mapping[int, OnsetCovariance], mode: int, load: float, names: Sequence[str],
                model_sigma: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Model-error terms of the residual covariance at ``mode`` and ``load`` [%].

    Parameters
    ----------
    onsets : mapping
        :func:`load_onset_covariances`.
    mode, load
        Mode code and load [%].
    names : sequence of str
        The active parameters, in the order of ``model_sigma``.
    model_sigma : ndarray
        Their per-parameter 1-sigma model error [fraction].
    floor : float
        The smallest per-parameter model sigma [fraction] (``[residuals] model_sigma_floor``).

    Returns
    -------
    (ndarray, ndarray or None)
        The per-parameter sigma to put on the diagonal (``floor`` for the parameters the onset
        covariance covers: their error is all in it) and the full onset covariance on ``names``
        (None outside the band).
    """
    oc = onsets.get(int(mode))
    if oc is None or not math.isfinite(float(load)) or not oc.applies(load):
        return model_sigma, None
    pos, block = oc.sub(names)
    if pos.size == 0:
        return model_sigma, None
    ms = np.array(model_sigma, float, copy=True)
    ms[pos] = floor
    full = np.zeros((len(names), len(names)))
    full[np.ix_(pos, pos)] = block
    return ms, full


# ---------------------------------------------------------------------------------------- measurement
def _errors(model, mode: str, code: int, band, names, seed: int, per_load: int, step: float) -> np.ndarray:
    """Relative errors (points x names) of ``model`` against the settled twin over ``band`` [-]."""
    from ..ddmodel.doe import AVERAGE_TIME, SETTLE_MAX_TIME, SETTLE_TOLERANCE, SETTLE_WINDOW, condition_points
    from ..twin import EngineTwin
    from ..uds.warm_start import warm_start

    loads = np.arange(band[0], band[1] + 1e-9, step)
    pts = []
    for i, ld in enumerate(loads):
        pts += condition_points(mode, [float(ld)], per_load, seed=seed + i, sampler="random")
    tw = EngineTwin(pts)
    warm_start(tw)
    tw.settle(max_time=SETTLE_MAX_TIME, tolerance=SETTLE_TOLERANCE, window=SETTLE_WINDOW)
    acc = {k: np.zeros(tw.batch) for k in names}
    n = max(1, int(round(AVERAGE_TIME / tw.dt)))
    for _ in range(n):
        tw.step()
        for k in names:
            acc[k] += np.asarray(tw.outputs[k], float).reshape(-1)
    rows = []
    for j, p in enumerate(pts):
        c = p.to_dict()
        c["mode"] = code
        vals, _ = model.predict_one(c)
        rows.append([acc[k][j] / n / vals[k] - 1.0 for k in names])
    return np.array(rows)


def measure(model=None, rank: int = 2, per_load: int = 4, step: float = 0.125, seed: int = 1000) -> dict:
    """Measure the onset covariance of ``model`` (default: the shipped one) per mode.

    Directions from one draw (``seed``), amplitudes and residuals as the largest over it and an
    independent second draw (``seed + 4000``); the held-out healthy J of the second draw with the
    directions of the first is returned as ``check`` (with the per-parameter band's J beside it).
    """
    if model is None:
        from ..ddmodel.default import load_default_model

        model = load_default_model()
    from ..ddmodel.conditions import _onset_bands

    onset = _onset_bands(model)
    out = {}
    for code, mode in _MODES.items():
        if code not in onset:
            continue
        lo, hi, ex = onset[code]
        names = sorted(ex)
        a = _errors(model, mode, code, (lo, hi), names, seed, per_load, step)
        b = _errors(model, mode, code, (lo, hi), names, seed + 4000, per_load, step)
        _, s, vt = np.linalg.svd(a, full_matrices=False)
        v = vt[:rank]
        both = np.vstack([a, b])
        amp = np.abs(both @ v.T).max(axis=0)
        res = np.abs(both - (both @ v.T) @ v).max(axis=0)
        amp_a = np.abs(a @ v.T).max(axis=0)
        res_a = np.abs(a - (a @ v.T) @ v).max(axis=0)
        cov_a = v.T @ np.diag(amp_a**2) @ v + np.diag(res_a**2)
        j_new = np.einsum("ij,jk,ik->i", b, np.linalg.inv(cov_a), b)
        j_old = ((b / np.array([ex[k] for k in names])) ** 2).sum(axis=1)
        out[mode] = {"parameters": names, "directions": np.round(v, 5).tolist(),
                     "amplitude_max": [float(f"{x:.5f}") for x in amp], "residual_max": [float(f"{x:.5f}") for x in res],
                     "model_created": str(getattr(model, "created", "")),
                     "energy": [round(float(x), 4) for x in (s**2 / np.sum(s**2))],
                     "points": int(both.shape[0]), "load_band": [lo, hi],
                     "check": {"healthy_J_max": round(float(j_new.max()), 2), "band_J_max": round(float(j_old.max()), 2),
                               "largest_error": [round(float(x), 5) for x in np.abs(both).max(axis=0)]}}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="measure the DD reference's error covariance in the scavenge-onset band")
    ap.parse_args(argv)
    got = measure()
    for mode, d in got.items():
        print(f"[low_load.onset.{mode}]   # {d['points']} twin points at {d['load_band'][0]}-{d['load_band'][1]} % "
              f"load; energy of the directions {d['energy']}; held-out healthy J max {d['check']['healthy_J_max']} "
              f"(per-parameter band: {d['check']['band_J_max']}); largest error {d['check']['largest_error']}")
        for k in ("parameters", "directions", "amplitude_max", "residual_max", "model_created"):
            v = d[k]
            print(f"{k} = " + (f'"{v}"' if isinstance(v, str) else repr(v).replace("'", '"')))
    return 0


if __name__ == "__main__":
    sys.exit(main())
