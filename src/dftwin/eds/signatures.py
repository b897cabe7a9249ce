"""Fault signatures of the monitored parameters (``data/signatures/*.json``).

A signature says how the residuals (relative deviations RD of the monitored
parameters as the EDS sees them) move when one explanation of size ``theta``
holds: a sensor reading in error by ``theta`` (fraction), a component degraded
by ``theta`` (fraction of its healthy figure). The files are written by the
twin (``python -m dftwin.eds.build_signatures`` for the sensors; the
degradation file by the twin's degradation builder, same schema
``dftwin-signatures/1``).

:class:`SignatureSet` holds one mode's hypotheses on the parameter axis of the
EDS and returns, at a load, each hypothesis' response as breakpoints
``(sizes, rd)``: RD is piecewise linear in ``theta`` between the simulated
sizes (0 at theta = 0), and continues along the outermost secant beyond them.
Between grid loads the responses are interpolated linearly; outside the grid
the nearest grid load is used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..errors import DataFileError

SCHEMA = "dftwin-signatures/1"
#: Far breakpoint of the secant extrapolation [fraction].
_FAR = 1.0


@dataclass
class Hypothesis:
    """One explanation with a signature."""

    name: str
    kind: str                 #: "sensor" or "degradation"
    target: str               #: sensor name or component name
    sizes: np.ndarray         #: (k,) breakpoints of theta, sorted, 0 included
    rd: np.ndarray            #: (n_loads, k, n_params) RD at the breakpoints
    positive: bool = False    #: theta >= 0 only (a degradation cannot be negative)
    advice: str = ""
    #: (n_a, n_b, n_loads, k, n_params) RD on the boundary-condition corners of the set, or None
    rd_cond: np.ndarray | None = None


class SignatureSet:
    """The hypotheses of one mode, on a given parameter axis.

    Parameters
    ----------
    loads : sequence of float
        Grid loads [% MCR].
    hypotheses : list of Hypothesis
    """

    def __init__(self, loads, hypotheses: list[Hypothesis], pairs: list | None = None,
                 conditions: dict[str, list[float]] | None = None) -> None:
        self.loads = np.asarray(loads, float)
        #: boundary-condition grid of ``Hypothesis.rd_cond``: two names with their corner values
        self.conditions = {k: np.asarray(v, float) for k, v in (conditions or {}).items()}
        self.hypotheses = hypotheses
        #: ``(name, targets, sizes_a, sizes_b, rd)`` with rd (loads, ka, kb, n_params): simulated together
        self.pairs = pairs or []
        self.names = [h.name for h in hypotheses]
        self._cache: tuple[float, list] | None = None

    def pairs_at(self, load: float) -> list[tuple[str, tuple[str, str], np.ndarray, np.ndarray, np.ndarray]]:
        """Per pair ``(name, targets, sizes_a, sizes_b, rd)`` at ``load``: rd shape (ka, kb, n_params)."""
        ld = self.loads
        x = float(np.clip(load, ld[0], ld[-1]))
        j = int(np.clip(np.searchsorted(ld, x) - 1, 0, len(ld) - 2)) if len(ld) > 1 else 0
        w = 0.0 if len(ld) == 1 else (x - ld[j]) / (ld[j + 1] - ld[j])
        out = []
        for name, targets, sa, sb, rd in self.pairs:
            g = rd[j] if len(ld) == 1 else (1.0 - w) * rd[j] + w * rd[j + 1]
            out.append((name, targets, sa, sb, g))
        return out

    def _condition_weights(self, conditions) -> np.ndarray | None:
        """Bilinear weights (n_a, n_b) of ``conditions`` on the corner grid (clamped), or None."""
        if len(self.conditions) != 2 or not conditions:
            return None
        ws = []
        for name, grid in self.conditions.items():
            try:
                x = float(conditions[name])
            except (KeyError, TypeError, ValueError):
                return None
            if not np.isfinite(x):
                return None
            w = np.zeros(grid.size)
            if grid.size == 1:
                w[0] = 1.0
            else:
                x = float(np.clip(x, grid[0], grid[-1]))
                j = int(np.clip(np.searchsorted(grid, x) - 1, 0, grid.size - 2))
                f = (x - grid[j]) / (grid[j + 1] - grid[j])
                w[j], w[j + 1] = 1.0 - f, f
            ws.append(w)
        return np.outer(ws[0], ws[1])

    def at(self, load: float, conditions=None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per hypothesis ``(sizes, rd)`` at ``load``: rd shape (k, n_params).

        ``conditions`` (a mapping with the set's boundary-condition names, e.g. ambient and
        charge air coolant temperature [K]) selects the response at those conditions, bilinear
        between the simulated corners, for hypotheses simulated on them; without it (or for
        the others) the nominal response is used.
        """
        cw = self._condition_weights(conditions)
        key = (float(load), None if cw is None else tuple(np.round(cw.ravel(), 4)))
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        ld = self.loads
        x = float(np.clip(load, ld[0], ld[-1]))
        j = int(np.clip(np.searchsorted(ld, x) - 1, 0, len(ld) - 2)) if len(ld) > 1 else 0
        w = 0.0 if len(ld) == 1 else (x - ld[j]) / (ld[j + 1] - ld[j])
        out = []
        for h in self.hypotheses:
            src = h.rd if cw is None or h.rd_cond is None else np.tensordot(cw, h.rd_cond, axes=([0, 1], [0, 1]))
            rd = src[j] if len(ld) == 1 else (1.0 - w) * src[j] + w * src[j + 1]
            out.append((h.sizes, rd))
        self._cache = (key, out)
        return out


def _breakpoints(sizes: np.ndarray, full: np.ndarray, kind: str, positive: bool) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints of theta and the response there: ``full`` (k, loads, params) -> (loads, k', params)."""
    n_loads, n_par = full.shape[1], full.shape[2]
    order = np.argsort(sizes)
    sizes, full = sizes[order], full[order]
    # breakpoints: 0 (no deviation) and the far points beyond the simulated sizes
    pts = list(sizes)
    vals = [full[i] for i in range(len(sizes))]
    if 0.0 not in pts:
        pts.append(0.0)
        vals.append(np.zeros((n_loads, n_par)))
    o = np.argsort(pts)
    pts = [pts[i] for i in o]
    vals = [vals[i] for i in o]
    # far breakpoints, never a segment of zero width (a degradation grid may end at 1.0, a
    # misfiring cylinder): a sensor continues the secant from 0 through its outermost size; a
    # degradation, simulated at several severities, continues its last segment (its curvature)
    if pts[-1] > 0:
        far = max(_FAR, 3.0 * pts[-1])
        if kind == "degradation" and len(pts) >= 3:
            slope = (vals[-1] - vals[-2]) / (pts[-1] - pts[-2])
            vals.append(vals[-1] + slope * (far - pts[-1]))
        else:
            vals.append(vals[-1] * (far / pts[-1]))
        pts.append(far)
    if pts[0] < 0:
        far = min(-_FAR, 3.0 * pts[0])
        vals.insert(0, vals[0] * (far / pts[0]))
        pts.insert(0, far)
    if positive:
        keep = [i for i, z in enumerate(pts) if z >= 0.0]
        pts = [pts[i] for i in keep]
        vals = [vals[i] for i in keep]
    return np.asarray(pts, float), np.stack(vals, axis=1)


def _on_axis(rd: np.ndarray, params: list[str], axis: list[str]) -> np.ndarray:
    """``rd`` (..., params) onto the EDS parameter axis (missing parameters: 0)."""
    pos = {p: i for i, p in enumerate(params)}
    full = np.zeros(rd.shape[:-1] + (len(axis),))
    for k, p in enumerate(axis):
        if p in pos:
            full[..., k] = rd[..., pos[p]]
    return full


def _hyp_from_doc(name: str, d: dict, params: list[str], axis: list[str], n_loads: int, where: str) -> Hypothesis:
    try:
        kind = str(d["kind"])
        target = str(d.get("target", name))
        size = float(d["size"])
        if "rd_by_size" in d:
            sizes = np.asarray(d["sizes"], float)
            rd = np.asarray(d["rd_by_size"], float)  # (k, loads, params)
        else:
            sizes = np.array([size])
            rd = np.asarray(d["rd"], float)[None]
        rd_cond = np.asarray(d["rd_by_condition"], float) if "rd_by_condition" in d else None
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFileError(f"{where}: hypothesis {name}: {exc}") from None
    if rd.ndim != 3 or rd.shape[1] != n_loads or rd.shape[2] != len(params):
        raise DataFileError(f"{where}: hypothesis {name}: rd has shape {rd.shape[1:]}, expected ({n_loads}, {len(params)})")
    if rd_cond is not None and (rd_cond.ndim != 5 or rd_cond.shape[2:] != rd.shape):
        raise DataFileError(f"{where}: hypothesis {name}: rd_by_condition has shape {rd_cond.shape}, "
                            f"expected (corners, corners) + {rd.shape}")
    positive = kind == "degradation" or bool(d.get("positive", False))
    pts, arr = _breakpoints(sizes, _on_axis(rd, params, axis), kind, positive)
    cond = None
    if rd_cond is not None:
        full = _on_axis(rd_cond, params, axis)
        cond = np.stack([np.stack([_breakpoints(sizes, full[ia, ib], kind, positive)[1]
                                   for ib in range(full.shape[1])]) for ia in range(full.shape[0])])
    return Hypothesis(name, kind, target, pts, arr, positive, str(d.get("advice", "")), cond)


def load_signature_doc(doc: dict, axis: list[str], where: str) -> dict[str, SignatureSet]:
    """Signature sets per mode key from a parsed file, on the parameter axis ``axis``."""
    if doc.get("schema") != SCHEMA:
        raise DataFileError(f"{where}: schema {doc.get('schema')!r}, expected {SCHEMA!r}")
    params = list(doc["parameters"])
    out = {}
    for mode, m in doc["modes"].items():
        loads = list(m["loads"])
        hyps = [_hyp_from_doc(n, h, params, axis, len(loads), where) for n, h in m["hypotheses"].items()]
        pairs = []
        pos = {p: i for i, p in enumerate(params)}
        for n, h in (m.get("pairs") or {}).items():
            rd = np.asarray(h["rd"], float)  # (loads, ka, kb, params)
            full = np.zeros(rd.shape[:3] + (len(axis),))
            for k, p in enumerate(axis):
                if p in pos:
                    full[..., k] = rd[..., pos[p]]
            pairs.append((n, tuple(h["targets"]), np.asarray(h["sizes"][0], float), np.asarray(h["sizes"][1], float), full))
        cond = m.get("conditions")
        if cond is not None and (len(cond) != 2 or any(len(v) < 1 for v in cond.values())):
            raise DataFileError(f"{where}: modes.{mode}.conditions: two boundary conditions with their corner values")
        out[mode] = SignatureSet(loads, hyps, pairs, conditions=cond)
    return out


def read_signatures(name: str) -> dict | None:
    """The parsed file ``<name>.json`` of the engine in force's signatures folder, or None when it does not exist."""
    from ..engines import active

    f = active().signatures / f"{name}.json"
    try:
        text = f.read_text(encoding="utf-8")
    except (FileNotFoundError, OSError):
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFileError(f"data/signatures/{name}.json: not valid JSON ({exc})") from None


def load_shipped(axis: list[str]) -> tuple[dict[str, list[SignatureSet]], dict]:
    """Sensor and (when shipped) degradation signature sets per mode key, and the raw sensor doc."""
    sensor = read_signatures("sensor")
    if sensor is None:
        raise DataFileError("data/signatures/sensor.json: missing; run python -m dftwin.eds.build_signatures")
    sets: dict[str, list[SignatureSet]] = {}
    for mode, s in load_signature_doc(sensor, axis, "data/signatures/sensor.json").items():
        sets.setdefault(mode, []).append(s)
    deg = read_signatures("degradation")
    if deg is not None:
        for mode, s in load_signature_doc(deg, axis, "data/signatures/degradation.json").items():
            sets.setdefault(mode, []).append(s)
    return sets, sensor
