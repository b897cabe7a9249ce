"""Build the DD model shipped with an engine data set (default 9L50DF: ``src/dftwin/data/model/``).

``--engine NAME|DIR`` (default 9L50DF) picks the engine (:mod:`dftwin.engines`): the DoE runs on
its twin and the model goes into its data set's ``model`` folder.

Default (``--regressor slice``): the envelope design with its adaptive step
(:func:`dftwin.ddmodel.build.run_default_design`), the load-slice surfaces, the held-out
test set (accuracy table and error bands in ``metrics.json`` / ``model.json``) and the
figure ``docs/figures/dd_error_vs_load.png``.  ``--regressor mlp`` trains the paper's
7-10-7-1 trainbr networks (``--design paper``: Table 2) instead, evaluated on the same
held-out set.  Run after any change of the engine or ECS data files:

    python tools/build_default_model.py [--engine 6L50DF] [--workers 2] [--seed 0]

The DoE tables are written to ``build/`` (not shipped).
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import pandas as pd

from dftwin.ddmodel.build import evaluate_heldout, heldout_table_text, run_default_design, run_heldout
from dftwin.ddmodel.default import data_hash
from dftwin.ddmodel.doe import run_doe, write_doe
from dftwin.defaults import DEFAULT_RESTARTS
from dftwin.engines import DEFAULT, is_default, resolve, using

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--regressor", choices=("slice", "mlp"), default="slice")
    ap.add_argument("--design", choices=("default", "paper"), default="default")
    ap.add_argument("--engine", default=DEFAULT, help=f"shipped engine name or data set folder (default {DEFAULT})")
    ap.add_argument("--restarts", type=int, default=DEFAULT_RESTARTS, help="mlp only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", help="model folder (default: the engine data set's model folder)")
    ap.add_argument("--doe", help="reuse a DoE parquet (skips the design run)")
    ap.add_argument("--heldout", help="reuse a held-out parquet")
    ap.add_argument("--rounds", type=int, default=6, help="adaptive refinement steps of the default design")
    ap.add_argument("--per-round", type=int, default=12, help="largest number of load levels added per mode and step")
    ap.add_argument("--heldout-per-mode", type=int, default=400, help="held-out test points per mode")
    args = ap.parse_args()
    engine = resolve(args.engine)
    with using(engine):  # the DoE workers inherit the engine ($DFTWIN_ENGINE)
        build(args, engine)


def build(args, engine) -> None:
    target = engine.model
    out = Path(args.out) if args.out else target
    tag = "" if is_default(engine) else f"_{engine.name}"
    t0 = time.perf_counter()
    info: dict = {}
    if args.doe:
        df = pd.read_parquet(args.doe)
    elif args.design == "default":
        df, info = run_default_design(seed=args.seed, workers=args.workers, rounds=args.rounds,
                                      per_round=args.per_round)
    else:
        df = run_doe(design="paper", workers=args.workers)
    t_doe = time.perf_counter() - t0
    write_doe(df, BUILD / f"doe_{args.design}{tag}.parquet")
    print(f"DoE ({args.design}): {len(df)} experiments in {t_doe:.1f} s, not settled: "
          f"{int((~df['converged'].astype(bool)).sum())}; {json.dumps(info.get('added_loads', []))}")
    t1 = time.perf_counter()
    if args.regressor == "slice":
        from dftwin.ddmodel.slicemodel import train_slice_model

        model = train_slice_model(df, where=f"{args.design} design")
    else:
        from dftwin.ddmodel import train_ddmodel

        model = train_ddmodel(df, restarts=args.restarts, seed=args.seed, workers=args.workers)
    t_train = time.perf_counter() - t1
    t2 = time.perf_counter()
    test = pd.read_parquet(args.heldout) if args.heldout else run_heldout(args.heldout_per_mode, workers=args.workers)
    write_doe(test, BUILD / f"heldout{tag}.parquet")
    t_test = time.perf_counter() - t2
    table = evaluate_heldout(model, test)
    model.training.update({"twin_data_hash": data_hash(), "design": args.design, "doe_rows": int(len(df)),
                           "doe_wall_time_s": t_doe, "train_wall_time_s": t_train, "heldout_wall_time_s": t_test,
                           "design_info": info, "seed": int(args.seed), "engine": engine.name,
                           "rounds": int(args.rounds), "per_round": int(args.per_round)})
    if out.exists() and out == target:
        shutil.rmtree(out)
    model.save(out)
    (out / "metrics.json").write_text(json.dumps(table, indent=1) + "\n")
    from dftwin.ddmodel.figures import plot_error_vs_load

    plot_error_vs_load(model, test, ROOT / "docs" / "figures" / f"dd_error_vs_load{tag}.png")
    print(heldout_table_text(table))
    print(f"DoE {t_doe:.1f} s, training {t_train:.1f} s, held-out {t_test:.1f} s; model in {out}")


if __name__ == "__main__":
    main()
