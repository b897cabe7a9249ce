"""U-1 correction times of the full UDS loop for candidate diesel governor / inertia values (issue #14 part 4).

The paper corrects the speed sensor at 15 s and the boost sensor at 20 s (faults at 10 s);
the twin at 19.0 and 29.3 s. This tool measures what the diesel governor dynamics can
change: for each candidate it writes a temporary engine data set (the shipped 9L50DF files,
with the candidate's ``[governor.diesel]`` gains and speed filter in a copy of ``ecs.toml``
and its engine + generator inertia in a copy of ``engine_9l50df.toml``), runs
``dftwin case U-1`` on it with the shipped DD model (governor gains and inertia leave every
settled state, so the model's references, unchanged) and prints the correction times with
the U-1 figures the issue holds (boost drop 0.17 +- 0.04, lambda 2.1-4.5 in 10-11 s).

Nothing in the package data is changed. Usage::

    PYTHONPATH=src python tools/u1_correction_times.py                 # shipped + the default candidates
    PYTHONPATH=src python tools/u1_correction_times.py 9,5,0,0.2,12000  # kp,ki,kd,speed_filter,inertia
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "src" / "dftwin" / "data"

#: kp, ki [1/s], kd [s], speed filter [s], engine + generator inertia [kg m2]; the shipped set first,
#: then the best of a grid searched on the twin alone (EDS timing emulated) and re-run here
DEFAULT = ["7,6,0.2,0.2,14000", "9,4,0.2,0.2,14000", "9,6,0,0.2,12000", "9,5,0,0.2,12000", "8,6,0,0.15,12000",
           "9,6,0.2,0.2,12000", "5,4,0.2,0.2,14000", "12,4,0.2,0.1,8000"]


def _set(text: str, section: str, key: str, value: float) -> str:
    """``text`` with ``key = value`` replaced in TOML ``[section]`` (comments kept)."""
    head = text.index(f"[{section}]\n")
    nxt = text.find("\n[", head + 1)
    body = text[head:nxt if nxt > 0 else len(text)]
    new, n = re.subn(rf"(?m)^({re.escape(key)}\s*=\s*)[-+0-9.eE]+", lambda m: f"{m.group(1)}{value!r}", body, count=1)
    if n != 1:
        raise KeyError(f"{section}.{key}")
    return text[:head] + new + text[head + len(body):]


def run(candidate: str, workdir: Path) -> dict:
    """Correction times and U-1 figures of one candidate ``kp,ki,kd,speed_filter,inertia``."""
    kp, ki, kd, sf, inertia = (float(x) for x in candidate.split(","))
    ecs = (DATA / "ecs.toml").read_text()
    for k, v in (("kp", kp), ("ki", ki), ("kd", kd), ("speed_filter", sf)):
        ecs = _set(ecs, "governor.diesel", k, v)
    spec = _set((DATA / "engine_9l50df.toml").read_text(), "engine", "inertia", inertia)
    ds = workdir / "engine"
    ds.mkdir(exist_ok=True)
    (ds / "ecs.toml").write_text(ecs)
    (ds / "engine.toml").write_text(spec)
    manifest = (DATA / "engines" / "9L50DF" / "dataset.toml").read_text()
    manifest = re.sub(r'(?m)^(\w+) = "\.\./\.\./([^"]+)"',
                      lambda m: f'{m.group(1)} = "{(DATA / m.group(2)).as_posix()}"', manifest)
    manifest = re.sub(r'(?m)^spec = "[^"]+"', 'spec = "engine.toml"', manifest)
    manifest = re.sub(r'(?m)^ecs = "[^"]+"', 'ecs = "ecs.toml"', manifest)
    manifest = re.sub(r'(?m)^name = "9L50DF"', 'name = "9L50DF-u1-candidate"', manifest)
    (ds / "dataset.toml").write_text(manifest)
    out = workdir / "case"
    env = dict(os.environ, DFTWIN_CACHE=str(workdir / "cache"))
    env.pop("DFTWIN_ENGINE", None)
    subprocess.run([sys.executable, "-m", "dftwin.cli", "case", "U-1", "--out", str(out), "--force",
                    "--engine", str(ds), "--model", str(DATA / "model")], env=env, check=True, capture_output=True)
    rows = {q["quantity"]: q for q in json.loads((out / "summary.json").read_text())["paper_comparison"]}
    return {k: rows[k]["twin"] for k in ("speed_correction_time", "boost_correction_time", "boost_max_drop",
                                          "lambda_range_10_11s", "actual_speed_drop")}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("candidates", nargs="*", help="kp,ki,kd,speed_filter,inertia (default: a built-in list)")
    args = ap.parse_args(argv)
    print(f"{'kp,ki,kd,sf,J':>22} | {'speed CF s':>10} {'boost CF s':>10} | {'boost drop':>10} {'lambda 10-11 s':>14} "
          f"{'speed drop':>10}   (paper 15 / 20 s, 0.17 +- 0.04, 2.2-3.9 accepted 2.1-4.5, 0.05)")
    with tempfile.TemporaryDirectory() as tmp:
        for c in args.candidates or DEFAULT:
            r = run(c, Path(tmp))
            lo, hi = r["lambda_range_10_11s"]
            ok = 0.13 <= r["boost_max_drop"] <= 0.21 and lo >= 2.1 and hi <= 4.5
            print(f"{c:>22} | {r['speed_correction_time']:10.1f} {r['boost_correction_time']:10.1f} | "
                  f"{r['boost_max_drop']:10.3f} {lo:6.2f}-{hi:<7.2f} {r['actual_speed_drop']:10.3f}   "
                  f"{'U-1 figures held' if ok else 'U-1 figures broken'}", flush=True)


if __name__ == "__main__":
    main()
