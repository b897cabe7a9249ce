"""Running the campaign through a ``concurrent.futures`` executor, incrementally.

- :func:`run_case` runs one case in the current process (the UDS loop, in memory)
  and returns its scored result row; it never raises for a failing run (the row
  says ``crash``), so that one bad scenario cannot stop a campaign.
- :func:`campaign_executor` gives the executor: a local
  :class:`~concurrent.futures.ProcessPoolExecutor` (``workers`` processes) by
  default, or, with a scheduler address, the ``concurrent.futures`` face of a Dask
  distributed client (``distributed.Client(address).get_executor()``; dask is the
  optional extra ``distributed``, imported only then).
- :func:`run_campaign` submits every case not yet done, writes each row to a JSON
  Lines file as soon as it arrives (flushed; an interruption loses no finished
  run), resumes from that file, and shows a tqdm progress bar.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import traceback
from collections.abc import Iterable, Iterator
from concurrent.futures import BrokenExecutor, Executor, Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from .draw import CampaignCase
from .evaluate import crash_row, evaluate_run

#: Fresh local pools started when a worker process dies (the rest of the campaign runs on).
POOL_RESTARTS = 2

__all__ = ["run_case", "campaign_executor", "run_campaign", "read_results", "case_key"]


def _engine_ref(engine=None) -> str:
    """How a worker names the engine: a shipped name, or the data set folder (:mod:`dftwin.engines`)."""
    from ..engines import resolve

    ds = resolve(engine)
    return ds.name if ds.shipped else str(ds.directory)


def case_key(case: CampaignCase, engine=None) -> str:
    """Hash of a case's content and, for an engine other than the default, the engine (resuming
    reruns a case whose content or engine changed)."""
    from ..engines import is_default, resolve

    content = case.to_dict()
    if not is_default(resolve(engine)):
        content = {"case": content, "engine": _engine_ref(engine)}
    blob = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=4)
def _model(engine: str):
    from ..ddmodel.default import load_default_model
    from ..engines import using

    with using(engine):
        return load_default_model()


@functools.lru_cache(maxsize=256)
def _nominal(engine: str, mode: str, load: float, cond: tuple) -> dict[str, float]:
    """Settled healthy readings of ``engine`` at an operating point [signal units] (relative fault values)."""
    from ..engines import using
    from ..operating_point import OperatingPoint
    from ..uds.warm_start import settled_twin

    with using(engine):
        tw = settled_twin(OperatingPoint(mode, load, **dict(cond)))
    out = {}
    for k, v in tw.outputs.items():
        try:
            out[k] = float(v[0] if hasattr(v, "__len__") else v)
        except (TypeError, ValueError, IndexError):
            continue
    return out


def run_case(case: CampaignCase | dict, dt: float | None = None, engine: str | None = None) -> dict[str, Any]:
    """Run one case through the UDS (in memory) on ``engine`` and score it.

    Parameters
    ----------
    case : CampaignCase or dict
        The case, or its :meth:`CampaignCase.to_dict` (what travels to a worker).
    dt : float, optional
        Control step [s]; default the twin's.
    engine : str, optional
        Shipped engine name or data set folder (:mod:`dftwin.engines`); default the engine in force.

    Returns
    -------
    dict
        The result row (:func:`dftwin.campaign.evaluate.evaluate_run`) plus
        ``key`` (:func:`case_key`) and ``case`` (the case as a mapping); a run that
        raises gives a row with ``crash`` True and the traceback tail.
    """
    if isinstance(case, dict):
        case = CampaignCase.from_dict(case)
    try:
        from ..uds.simulation import UnifiedDigitalSystem

        eng = _engine_ref(engine)
        nominal = _nominal(eng, case.mode, float(case.load), tuple(sorted(case.conditions.items()))) \
            if case.needs_nominal() else None
        sc = case.scenario(nominal)
        kw = {} if dt is None else {"dt": dt}
        uds = UnifiedDigitalSystem(sc, model=_model(eng), engine=eng, **kw)
        res = uds.run(None, show_progress=False)
        row = evaluate_run(case, res.summary, res.events, res.columns, res.data, wall_time=res.wall_time)
        row["scenario"] = sc.to_dict()
    except Exception:  # noqa: BLE001 - one failing run must not stop the campaign; the row says why
        row = crash_row(case, traceback.format_exc())
    row["key"] = case_key(case, engine)
    row["case"] = case.to_dict()
    return row


@contextlib.contextmanager
def campaign_executor(workers: int = 2, scheduler: str | None = None) -> Iterator[Executor]:
    """The executor the campaign runs on (a context manager).

    Parameters
    ----------
    workers : int
        Local worker processes (>= 1), when no scheduler is given.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); the runs go
        to its workers. Needs the extra ``distributed`` (``pip install
        "dftwin[distributed]"``).

    Yields
    ------
    concurrent.futures.Executor
    """
    if scheduler:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError('--scheduler needs dask distributed: pip install "dftwin[distributed]"') from None
        client = Client(scheduler)
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    if workers < 1:
        raise ValueError(f"workers: {workers} is out of range; allowed: >= 1")
    ex = ProcessPoolExecutor(max_workers=workers)
    try:
        yield ex
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def read_results(path: str | Path) -> list[dict]:
    """Rows of a campaign JSON Lines file (a truncated last line is skipped)."""
    p = Path(path)
    if not p.exists():
        return []
    rows = []
    with p.open(encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a line cut by an interruption
    return rows


def _drop_partial_line(path: Path) -> None:
    """Cut a last line an interruption left without its newline (appending would corrupt the next row)."""
    if not path.exists():
        return
    with path.open("rb+") as fh:
        data = fh.read()
        if data and not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)


def _jsonable(obj: Any) -> Any:
    from ..uds.recorder import to_jsonable

    return to_jsonable(obj)


def run_campaign(cases: Iterable[CampaignCase], workers: int = 2, progress: bool = True, *,
                 executor: Executor | None = None, scheduler: str | None = None,
                 results_path: str | Path | None = None, resume: bool = True,
                 dt: float | None = None, engine=None) -> list[dict]:
    """Run every case and return one result row per case, in case order.

    Parameters
    ----------
    cases : iterable of CampaignCase
    workers : int
        Local processes when neither ``executor`` nor ``scheduler`` is given; 1
        runs in this process (no pool).
    progress : bool
        Show a tqdm bar (runs done of all, with the rate).
    executor : concurrent.futures.Executor, optional
        Use this executor (e.g. a Dask ``client.get_executor()``); not shut down here.
    scheduler : str, optional
        Dask scheduler address (:func:`campaign_executor`).
    results_path : str or Path, optional
        JSON Lines file: every row is appended as soon as its run ends.
    resume : bool
        With ``results_path``: rows already in the file whose ``key`` matches the
        case are reused, not run again, except rows of a lost worker
        (``worker_error``), which run again (False: the file is started afresh).
    dt : float, optional
        Control step [s] of every run.
    engine : str, path or EngineDataSet, optional
        The engine every run uses (:mod:`dftwin.engines`); default the engine in force. It travels
        to the workers with each case (a Dask worker does not share this process's environment).

    Returns
    -------
    list of dict
    """
    from tqdm import tqdm

    cases = list(cases)
    engine = _engine_ref(engine)
    keys = [case_key(c, engine) for c in cases]
    done: dict[str, dict] = {}
    fh = None
    if results_path is not None:
        rp = Path(results_path)
        rp.parent.mkdir(parents=True, exist_ok=True)
        if resume:
            _drop_partial_line(rp)
            wanted = set(keys)
            done = {r["key"]: r for r in read_results(rp) if r.get("key") in wanted and not r.get("worker_error")}
        else:
            rp.write_text("")
        fh = rp.open("a", encoding="utf-8")
    todo = [(i, c) for i, c in enumerate(cases) if keys[i] not in done]
    bar = tqdm(total=len(cases), initial=len(cases) - len(todo), desc="campaign", unit="run", disable=not progress,
               dynamic_ncols=True)

    def store(row: dict) -> None:
        done[row["key"]] = row
        if fh is not None:
            fh.write(json.dumps(_jsonable(row)) + "\n")
            fh.flush()
            with contextlib.suppress(OSError):
                os.fsync(fh.fileno())
        bar.update(1)
        if row.get("crash"):
            bar.set_postfix_str(f"crash in {row['id']}", refresh=False)

    try:
        if not todo:
            pass
        elif executor is None and scheduler is None and workers <= 1:
            for _, c in todo:
                store(run_case(c, dt, engine))
        else:
            pending = [i for i, _ in todo]
            for _attempt in range(1 + POOL_RESTARTS):
                lost = _run_on_executor(cases, pending, executor, workers, scheduler, dt, store, engine)
                if not lost or executor is not None or scheduler is not None:
                    break
                pending = lost  # a worker process died (the pool is broken): a fresh pool runs the rest
            for i in lost:
                store(_worker_error_row(cases[i], keys[i], "worker process lost (broken pool)"))
    finally:
        bar.close()
        if fh is not None:
            fh.close()
    return [done[k] for k in keys]


def _worker_error_row(case: CampaignCase, key: str, why: str) -> dict:
    row = crash_row(case, f"worker error: {why}")
    row.update(key=key, case=case.to_dict(), worker_error=True)
    return row


def _run_on_executor(cases, pending, executor, workers, scheduler, dt, store, engine=None) -> list[int]:
    """Submit ``pending`` case indices, store each row as it ends; return the indices lost with a broken pool."""
    lost: list[int] = []
    with contextlib.ExitStack() as stack:
        ex = executor if executor is not None else stack.enter_context(campaign_executor(workers, scheduler))
        futs: dict[Future, int] = {ex.submit(run_case, cases[i].to_dict(), dt, engine): i for i in pending}
        try:
            for f in as_completed(futs):
                i = futs[f]
                try:
                    row = f.result()
                except BrokenExecutor:
                    lost.append(i)
                    continue
                except Exception as exc:  # noqa: BLE001 - a lost task: record it (rerun on resume), go on
                    row = _worker_error_row(cases[i], case_key(cases[i], engine), repr(exc))
                store(row)
        except BaseException:
            for f in futs:
                f.cancel()
            raise
    return sorted(lost)


def wall_summary(rows: list[dict]) -> dict[str, float]:
    """Sum and median of the per-run wall times [s]."""
    w = sorted(r["wall_s"] for r in rows if isinstance(r.get("wall_s"), (int, float)) and math.isfinite(r["wall_s"]))
    if not w:
        return {"n": 0}
    return {"n": len(w), "sum_s": float(sum(w)), "median_s": float(w[len(w) // 2])}
