"""The default DD model: shipped with the package, or built once and cached.

Resolution order for :func:`load_default_model`:

1. an explicit directory (``--model DIR``);
2. ``$DFTWIN_MODEL`` if set;
3. the model shipped in the package (``dftwin/data/model/``), fitted on the
   twin's default (envelope) design by ``tools/build_default_model.py``;
4. a model in the user cache (``$DFTWIN_CACHE`` or ``~/.cache/dftwin/model``),
   built there on first use (DoE + training, with progress bars, a few
   minutes) when the package holds none or it was trained on other engine data.

A model whose ``model.json`` records a different engine/ECS data hash than the
installed data files is not used silently: it is rebuilt in the cache (3-4) or,
given explicitly, loaded with a warning.
"""

from __future__ import annotations

from ..tomlio import read_toml
import hashlib
import json
import os
import sys
import warnings
from pathlib import Path

from ..errors import ModelFileError


def data_hash() -> str:
    """SHA-256 (16 hex) of the *values* of the engine and ECS data files the twin is built from
    (those of the engine in force, :func:`dftwin.engines.active`).

    The parsed TOML is hashed, not the bytes: editing a comment or a source note does not
    invalidate a trained model, changing a number does.
    """

    from ..engines import active

    h = hashlib.sha256()
    ds = active()
    for f in (ds.spec, ds.ecs):
        data = read_toml(f, what="engine data file")
        h.update(json.dumps(data, sort_keys=True).encode())
    return h.hexdigest()[:16]


def _package_dir() -> Path:
    """The reference model folder of the engine in force's data set."""
    from ..engines import active

    return active().model


def _cache_dir() -> Path:
    """The user-cache model folder of the engine in force (``model`` for the default engine)."""
    from ..engines import active, is_default

    ds = active()
    root = Path(os.environ.get("DFTWIN_CACHE", Path.home() / ".cache" / "dftwin"))
    if is_default(ds):
        return root / "model"
    tag = ds.name if ds.shipped else f"{ds.name}-{hashlib.sha256(str(ds.directory).encode()).hexdigest()[:8]}"
    return root / f"model-{tag}"


def _matches(d: Path) -> bool:
    try:
        doc = json.loads((d / "model.json").read_text())
    except (OSError, ValueError):
        return False
    return doc.get("training", {}).get("twin_data_hash") == data_hash()


def build_model(directory: Path, *, design: str = "default", regressor: str = "slice", restarts: int | None = None,
                seed: int = 0, workers: int = 1, progress: bool = True, rounds: int = 2, heldout_per_mode: int = 400):
    """Run a DoE on the twin, fit the DD model, measure it on a held-out set, save it into ``directory``.

    Parameters
    ----------
    directory : path
        Where ``model.json``, ``weights.npz``, ``metrics.json`` and ``doe.parquet`` go.
    design : str
        ``"default"`` (envelope design + ``rounds`` adaptive steps) or ``"paper"`` (Table 2).
    regressor : str
        ``"slice"`` (load-slice surfaces, the shipped kind) or ``"mlp"`` (paper 7-10-7-1 trainbr).
    restarts : int, optional
        Restarts per network (``"mlp"`` only; default :data:`dftwin.defaults.DEFAULT_RESTARTS`).
    seed, workers, progress
        Seed of designs and training, twin/training worker processes, progress bars.
    rounds : int
        Adaptive steps of the default design.
    heldout_per_mode : int
        Held-out test points per mode (random, independent of the design).
    """
    import json

    from .build import evaluate_heldout, run_default_design, run_heldout
    from .doe import run_doe, write_doe

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if design == "default":
        df, _info = run_default_design(seed=seed, workers=workers, rounds=rounds, progress=progress)
    else:
        df = run_doe(design=design, workers=workers, progress=progress)
    write_doe(df, directory / "doe.parquet")
    if regressor == "slice":
        from .slicemodel import train_slice_model

        model = train_slice_model(df, where=f"{design} design")
    elif regressor == "mlp":
        from . import train_ddmodel

        from ..defaults import DEFAULT_RESTARTS

        model = train_ddmodel(df, restarts=restarts or DEFAULT_RESTARTS, seed=seed, progress=progress, workers=workers)
    else:
        raise ValueError(f"regressor: {regressor!r}; allowed 'slice' or 'mlp'")
    table = evaluate_heldout(model, run_heldout(heldout_per_mode, workers=workers))
    model.training.update({"twin_data_hash": data_hash(), "design": design, "seed": int(seed)})
    model.save(directory)
    (directory / "metrics.json").write_text(json.dumps(table, indent=1) + "\n")
    return model


def load_default_model(directory: str | os.PathLike | None = None):
    """The DD model to use (see module docstring for the resolution order).

    Raises
    ------
    ModelFileError
        An explicit ``directory`` that is missing, corrupt or of an unknown version.
    """
    from . import DDModel

    if directory is None and os.environ.get("DFTWIN_MODEL"):
        directory = os.environ["DFTWIN_MODEL"]
    if directory is not None:
        d = Path(directory)
        if not (d / "model.json").exists():
            raise ModelFileError(f"{d}: no DD model here (model.json missing); train one with `dftwin train`")
        model = DDModel.load(d)
        if not _matches(d):
            warnings.warn(f"{d}: DD model trained on other engine/ECS data than installed; its references may be off",
                          RuntimeWarning, stacklevel=2)
        return model
    for d in (_package_dir(), _cache_dir()):
        if (d / "model.json").exists() and _matches(d):
            return DDModel.load(d)
    d = _cache_dir()
    print(f"dftwin: no DD model for these engine data yet: building one in {d} (DoE on the twin + training, "
          "a few minutes, once)", file=sys.stderr)
    build_model(d, progress=True)
    return DDModel.load(d)
