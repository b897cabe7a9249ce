"""Controller configuration (``data/ecs.toml``) and lookup tables."""

from __future__ import annotations

from ..tomlio import read_toml
from pathlib import Path
from typing import Any

import numpy as np

from ..engine.xp import NUMPY
from ..errors import DftwinInputError


def load_ecs_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read the ECS data file (default: that of the engine in force, :func:`dftwin.engines.active`)."""
    if path is None:
        from ..engines import active

        return read_toml(active().ecs, what="ECS data file (ecs.toml)")
    return read_toml(path, what="ECS data file (ecs.toml)")


class Table1D:
    """Linear interpolation table, held flat outside its range (paper: EWG boost table)."""

    def __init__(self, x, y, name: str = "table", xp=NUMPY) -> None:
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        if self.x.shape != self.y.shape or self.x.size < 2 or np.any(np.diff(self.x) <= 0):
            raise DftwinInputError(f"ecs.toml: {name}: needs two equally long lists with increasing x")
        self.xp = xp
        self._xs, self._ys = (self.x.tolist(), self.y.tolist()) if xp.scalar else (self.x, self.y)

    def __call__(self, v):
        return self.xp.interp(v, self._xs, self._ys)
