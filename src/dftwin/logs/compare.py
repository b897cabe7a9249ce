"""Offline verdicts against online ones: the sensors flagged, their classification and first correction factor.

:func:`online_verdicts` reads the ``summary.json`` of a ``dftwin simulate`` run with the UDS enabled,
:func:`offline_verdicts` that of ``dftwin diagnose``; :func:`compare_verdicts` says whether they agree
(the same set of (sensor, classification), and every first correction factor present on both sides
within a relative tolerance). Used by ``benchmarks/bench_logs.py`` and the log tests.
"""

from __future__ import annotations

import math

#: Classifications that name a sensor.
SENSOR_CLASSES = ("sensor_abnormality", "sensor_failure")


def online_verdicts(summary: dict, since: float = 0.0) -> dict[tuple[str, str], float | None]:
    """``{(sensor, classification): first CF or None}`` of an online run, detections from ``since`` [s]."""
    out: dict[tuple[str, str], float | None] = {}
    for d in summary.get("detections", []):
        if d.get("classification") in SENSOR_CLASSES and d.get("signal") and float(d["time"]) >= since - 1e-9:
            out.setdefault((d["signal"], d["classification"]), None)
    for c in sorted(summary.get("corrections", []), key=lambda c: c["time"]):
        k = (c["signal"], "sensor_abnormality")
        if out.get(k) is None:
            out[k] = float(c["factor"])
    return out


def offline_verdicts(summary: dict) -> dict[tuple[str, str], float | None]:
    """``{(sensor, classification): first proposed CF or None}`` of an offline diagnosis."""
    return {(f["signal"], f["classification"]): f.get("cf_first")
            for f in summary.get("findings", []) if f["classification"] in SENSOR_CLASSES}


def compare_verdicts(online: dict, offline: dict, rel_tol: float = 0.005) -> dict:
    """Agreement of two verdict maps.

    Returns
    -------
    dict
        ``same_sensors`` (the same (sensor, classification) set), ``only_online``, ``only_offline``,
        ``cf`` (per key with a factor on both sides: online, offline, relative difference) and
        ``cf_within`` (every one within ``rel_tol``).
    """
    cf = {}
    for k, v in online.items():
        w = offline.get(k)
        if v is not None and w is not None and math.isfinite(v) and math.isfinite(w):
            cf[k] = {"online": v, "offline": w, "rel_diff": w / v - 1.0}
    return {"same_sensors": set(online) == set(offline), "only_online": sorted(set(online) - set(offline)),
            "only_offline": sorted(set(offline) - set(online)), "cf": cf,
            "cf_within": all(abs(c["rel_diff"]) <= rel_tol for c in cf.values())}
