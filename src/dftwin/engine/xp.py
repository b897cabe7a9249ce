"""Two array namespaces for one plant code: numpy for a batch, math for one engine.

The plant, the ECS and their components are written once against the small
namespace below (``where``, ``maximum``, ``minimum``, ``clip``, ``exp``,
``sqrt``, ``asarray``). A batch of engines uses :data:`NUMPY` (arrays over the
batch axis); a single engine in a scenario uses :data:`SCALAR` on Python
floats, which avoids numpy's per-call overhead on one-element arrays (~1 us per
operation against ~0.05 us) and makes a single-engine run several times faster
than real time. Both give the same numbers (tested).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np


def _s_where(c, a, b):
    return a if c else b


def _s_clip(v, lo, hi):
    return lo if v < lo else hi if v > hi else v


def _s_interp(v, xs, ys):
    if v <= xs[0]:
        return ys[0]
    if v >= xs[-1]:
        return ys[-1]
    for i in range(1, len(xs)):
        if v <= xs[i]:
            x0, x1 = xs[i - 1], xs[i]
            return ys[i - 1] + (ys[i] - ys[i - 1]) * (v - x0) / (x1 - x0)
    return ys[-1]  # pragma: no cover


def _s_isnan(v):
    return v != v


def _s_not(v):
    return not v


def _np_clip(v, lo, hi):
    # what np.clip computes (its documented equivalent), without its Python-level dispatch
    # (~5 us a call, dozens of calls per batch step)
    return np.minimum(np.maximum(v, lo), hi)


NUMPY = SimpleNamespace(
    where=np.where, maximum=np.maximum, minimum=np.minimum, clip=_np_clip, exp=np.exp, sqrt=np.sqrt,
    interp=np.interp, isnan=np.isnan, logical_not=np.logical_not, scalar=False,
)

SCALAR = SimpleNamespace(
    where=_s_where, maximum=max, minimum=min, clip=_s_clip, exp=math.exp, sqrt=math.sqrt,
    interp=_s_interp, isnan=_s_isnan, logical_not=_s_not, scalar=True,
)
