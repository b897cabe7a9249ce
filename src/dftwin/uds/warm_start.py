"""Fast healthy initial states: a settled twin for any operating point.

Settling a twin from a rough guess takes minutes of engine time. A table of
settled states over load (both modes, nominal conditions) is computed once per
engine/ECS data (10-20 s, one batch; one line on stderr says so) and cached in
memory and in the user cache directory (``$DFTWIN_CACHE`` or
``~/.cache/dftwin``); a run starts from the state interpolated at its load and
settles the rest in seconds.

The cache cannot lie: its key holds the dftwin version and a hash of the
engine and ECS data values (plus control step, load model and table loads),
and an entry is validated on load (both modes present, the twin's state shape,
every value finite). An entry that fails is rebuilt. Concurrent builders are
safe: each writes its own temporary file and renames it into place.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..operating_point import OperatingPoint
from ..twin import DEFAULT_DT, EngineTwin

TABLE_LOADS = np.array([0.0, 10.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0, 75.0, 80.0, 85.0, 90.0, 95.0, 100.0, 105.0, 110.0])
MODES = ("diesel", "gas")
_MEMORY: dict[str, dict[str, np.ndarray]] = {}


def data_hash(twin: EngineTwin) -> str:
    """SHA-256 (16 hex) of the engine and ECS data values ``twin`` is built from."""
    blob = json.dumps([twin.plant.spec.data, twin.ecs.config], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cache_key(twin: EngineTwin) -> str:
    """Cache key: dftwin version, data hash, control step, load model and table loads."""
    from .. import __version__

    blob = json.dumps([__version__, data_hash(twin), twin.dt, twin.load_model, TABLE_LOADS.tolist()], default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _cache_dir() -> Path:
    return Path(os.environ.get("DFTWIN_CACHE", Path.home() / ".cache" / "dftwin"))


def cache_path(twin: EngineTwin) -> Path:
    """The cache file of ``twin``'s table."""
    return _cache_dir() / f"warm_start_{cache_key(twin)}.npz"


def _n_states(template: EngineTwin) -> int:
    """Rows of a snapshot: the plant state and one integrator per controller (see EngineTwin.snapshot)."""
    return int(np.asarray(template.x).shape[0]) + len(template._pids())


def table_problem(tab: object, n_states: int) -> str | None:
    """Why ``tab`` is not a usable table (None: it is): modes, shape (n_states, loads), finite."""
    if not isinstance(tab, dict):
        return "not a table"
    for m in MODES:
        a = tab.get(m)
        if a is None:
            return f"no {m} table"
        if not isinstance(a, np.ndarray) or a.shape != (n_states, len(TABLE_LOADS)):
            return f"{m} table of shape {getattr(a, 'shape', None)}, expected {(n_states, len(TABLE_LOADS))}"
        if not np.issubdtype(a.dtype, np.floating) or not np.all(np.isfinite(a)):
            return f"{m} table holds non-finite values"
    return None


def _load(path: Path, n_states: int) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            tab = {m: np.array(z[m]) for m in MODES if m in z.files}
    except Exception:  # unreadable or corrupt: rebuilt
        print(f"dftwin: warm-start cache {path} is unreadable: rebuilding it", file=sys.stderr)
        return None
    problem = table_problem(tab, n_states)
    if problem is not None:
        print(f"dftwin: warm-start cache {path} is invalid ({problem}): rebuilding it", file=sys.stderr)
        return None
    return tab


def _build(template: EngineTwin, path: Path, n_states: int) -> dict[str, np.ndarray]:
    print(f"dftwin: building the warm-start table (settled twin over load, both modes; 10-20 s, once per "
          f"dftwin version and engine data) in {path.parent}", file=sys.stderr, flush=True)
    pts = [OperatingPoint(m, float(l)) for m in MODES for l in TABLE_LOADS]
    tw = EngineTwin(pts, spec=template.plant.spec, ecs_config=template.ecs.config, load_model=template.load_model, dt=template.dt)
    tw.settle(max_time=400.0, tolerance=1e-7)
    snap = np.asarray(tw.snapshot(), dtype=float)
    n = len(TABLE_LOADS)
    tab = {"diesel": snap[:, :n].copy(), "gas": snap[:, n:].copy()}
    problem = table_problem(tab, n_states)
    if problem is not None:  # a twin that cannot settle healthy is a bug, never cached
        raise RuntimeError(f"warm start: the settled twin table is unusable ({problem})")
    _save(tab, path)
    return tab


def _save(tab: dict[str, np.ndarray], path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".tmp.npz", dir=path.parent)
    except OSError:
        return  # no cache directory: the table lives in memory only
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **tab)
        os.replace(tmp, path)
    except OSError:
        pass
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _table(template: EngineTwin) -> dict[str, np.ndarray]:
    key = cache_key(template)
    n_states = _n_states(template)
    tab = _MEMORY.get(key)
    if tab is not None and table_problem(tab, n_states) is None:
        return tab
    path = _cache_dir() / f"warm_start_{key}.npz"
    tab = _load(path, n_states)
    if tab is None:
        tab = _build(template, path, n_states)
    _MEMORY[key] = tab
    return tab


def settled_table(twin: EngineTwin) -> dict[str, np.ndarray]:
    """The warm-start table of ``twin``'s engine: per mode, the settled healthy state over
    :data:`TABLE_LOADS` (default conditions), built once and cached (memory, then disk)."""
    return _table(twin)


def warm_start(twin: EngineTwin) -> None:
    """Set every engine of ``twin`` to the settled table state at its mode and load."""
    tab = _table(twin)
    snaps = []
    for i, p in enumerate(twin.points):
        snaps.append([np.interp(float(twin.load[i]), TABLE_LOADS, row) for row in tab[p.mode]])
    twin.restore(np.array(snaps).T)


def settled_twin(op: OperatingPoint, dt: float = DEFAULT_DT, tolerance: float = 1e-6, **twin_kwargs) -> EngineTwin:
    """A single-engine twin settled (healthy sensors) at ``op``.

    Parameters
    ----------
    op : OperatingPoint
    dt : float
        Control step [s].
    tolerance : float
        Relative steadiness of every monitored output over 2 s.

    Raises
    ------
    RuntimeError
        The settled state holds non-finite values (never started from silently).
    """
    tw = EngineTwin([op], dt=dt, **twin_kwargs)
    warm_start(tw)
    tw.settle(max_time=300.0, tolerance=tolerance)
    bad = sorted(k for k, v in tw.values().items() if not np.all(np.isfinite(v)))
    if bad or not np.all(np.isfinite(np.asarray(tw.x, dtype=float))):
        raise RuntimeError(f"warm start: the twin settled at {op.mode} {op.load:g} % has non-finite values "
                           f"({', '.join(bad[:4]) or 'state'})")
    return tw
