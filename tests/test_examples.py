"""The example scenarios do what their comments say.

Every ``examples/*.toml`` except ``degradation_*`` (see
``tests/test_degradation_examples.py``) states its expected outcome in comment
lines, one per part of the summary::

    # expected detections: engine_speed sensor_abnormality      (or: none)
    # expected corrections: engine_speed 0.95238 +- 0.5 % at 15-25 s   (or: none; "any" for no factor check)
    # expected alarms: fuel_rack                                 (or: none)
    # expected mode changes: gas -> diesel                       (or: none)
    # expected shutdown: none

Each example is run through the whole UDS loop in memory (no files) and its
summary is compared with these lines: the set of (signal, classification) of
``summary["detections"]``, the corrected signals, their factors (the last
factor of a signal, relative tolerance in %) and the time of their first
correction, the signals of ``summary["alarms"]``, the ``from -> to`` of
``summary["mode_changes"]`` and ``summary["shutdown_time"]``. Whatever an
example says, a correction must leave the final corrected reading closer to
the truth than the raw reading (a wrong correction is worse than none); a
factor the EDS withdrew (its fault went away) must leave no factor at all.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from dftwin.scenario import load_scenario

EXAMPLES = sorted(p for p in (Path(__file__).resolve().parents[1] / "examples").glob("*.toml")
                  if not p.name.startswith("degradation_"))
_LINE = re.compile(r"^# expected (detections|corrections|alarms|mode changes|shutdown): (.+)$", re.M)
_CORRECTION = re.compile(r"^(\w+) (any|[0-9.]+ \+- [0-9.]+ %)(?: at ([0-9.]+)-([0-9.]+) s)?$")

# Examples whose true outcome is a defect of the code, not what the example should show:
# {stem: reason}. Kept strict, so that the fix of the defect is noticed.
KNOWN_DEFECTS: dict[str, str] = {}


def _expectations(path: Path) -> dict[str, str]:
    found = _LINE.findall(path.read_text())
    keys = [k for k, _ in found]
    assert sorted(keys) == sorted({"detections", "corrections", "alarms", "mode changes", "shutdown"}), \
        f"{path.name}: one '# expected <part>:' line each for detections, corrections, alarms, mode changes, shutdown"
    return {k: v.strip() for k, v in found}


def _items(text: str) -> list[str]:
    return [] if text == "none" else [t.strip() for t in text.split(",")]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_example_states_its_outcome(path):
    exp = _expectations(path)
    for item in _items(exp["corrections"]):
        assert _CORRECTION.match(item), f"{path.name}: bad correction expectation {item!r}"
    assert exp["shutdown"] in ("none", "yes")
    load_scenario(path)


@pytest.fixture(scope="module")
def model():
    from dftwin.ddmodel.default import load_default_model

    return load_default_model()


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.xfail(strict=True, reason=KNOWN_DEFECTS[p.stem]))
     if p.stem in KNOWN_DEFECTS else p for p in EXAMPLES],
    ids=lambda p: p.stem)
def test_example_outcome_through_the_loop(path, model):
    from dftwin.uds.simulation import run_scenario

    exp = _expectations(path)
    res = run_scenario(load_scenario(path), model=model, show_progress=False)
    s = res.summary

    detected = {(d["signal"], d["classification"]) for d in s.get("detections", [])}
    expected = {tuple(t.split()) for t in _items(exp["detections"])}
    assert detected == expected, s.get("detections")

    corrections = s.get("corrections", [])
    wanted = {}
    for item in _items(exp["corrections"]):
        sig, factor, t0, t1 = _CORRECTION.match(item).groups()
        wanted[sig] = (factor, t0, t1)
    assert {c["signal"] for c in corrections} == set(wanted), corrections
    for sig, (factor, t0, t1) in wanted.items():
        mine = [c for c in corrections if c["signal"] == sig]
        if factor != "any":
            value, tol = (float(x) for x in factor.replace("%", "").split("+-"))
            assert abs(mine[-1]["factor"] / value - 1.0) <= tol / 100.0, (sig, mine[-1]["factor"], value)
        if t0 is not None:
            assert float(t0) <= mine[0]["time"] <= float(t1), (sig, mine[0]["time"], t0, t1)
    for sig in wanted:
        true, raw, corrected = s["final"][sig], s["final_measured"][sig], s["final_corrected"][sig]
        if sig in s.get("correction_factors", {}):
            assert abs(corrected - true) < abs(raw - true), (sig, true, raw, corrected)
        else:  # withdrawn (the fault went away) or removed (the sensor failed): no factor left moving the reading
            last = [c for c in corrections if c["signal"] == sig][-1]
            if last.get("removed") is not None:  # failed: the loop shows its substitute, closer to the truth
                assert abs(corrected - true) < abs(raw - true), (sig, true, raw, corrected)
            else:
                assert last.get("withdrawn") is not None, last
                assert corrected == pytest.approx(raw, rel=1e-9), (sig, raw, corrected)

    alarms = {a["signal"] for a in s.get("alarms", [])}
    assert alarms == set(_items(exp["alarms"])), s.get("alarms")

    changes = [f'{m["from"]} -> {m["to"]}' for m in s.get("mode_changes", [])]
    assert changes == _items(exp["mode changes"]), s.get("mode_changes")

    if exp["shutdown"] == "none":
        assert s.get("shutdown_time") is None, s.get("shutdown_time")
    else:
        assert s.get("shutdown_time") is not None
    assert math.isfinite(s["final"]["engine_speed"])
