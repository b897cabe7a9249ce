"""The ``dftwin campaign`` sub-command (registered by ``dftwin.cli`` through :func:`register_cli`)."""

from __future__ import annotations

import argparse
import json
import textwrap
import time
from pathlib import Path

__all__ = ["register_cli", "cmd_campaign", "write_campaign_json"]

#: Results file (JSON Lines, one row per finished run) and table file in ``--out``.
RESULTS_FILE, CAMPAIGN_FILE = "results.jsonl", "campaign.json"


EXAMPLES = """\
examples:
  dftwin campaign --runs 200 --out runs/campaign            every family, 2 local workers
  dftwin campaign --runs 1000 --out runs/campaign           the same folder: runs only the 800 new cases
  dftwin campaign --runs 40 --families gain,stuck --duration-scale 0.25   short runs of two families
  dftwin campaign --runs 1000 --scheduler tcp://10.0.0.5:8786 --out runs/c  on a Dask cluster

About 2-6 s of wall time per 150 s run and worker (300 s for the healthy load profiles).
"""


def register_cli(sub) -> None:
    """Add ``campaign`` to ``sub`` (the object ``ArgumentParser.add_subparsers`` returns)."""
    from .draw import FAMILIES, FAMILY_DESCRIPTIONS

    fam_help = "\n".join(f"  {f:<19} {FAMILY_DESCRIPTIONS[f]}" for f in FAMILIES)
    description = textwrap.fill(
        "Draw seeded scenarios over every family an operator meets (sensor gains, offsets, drifts, delays, noise, "
        "frozen and wire-break sensors, faults around load steps, two and three simultaneous faults, actuator "
        "faults, gas leaks, mechanical degradations, low loads, Table 2 corners, healthy load profiles; realistic "
        "noise on every sensor), run them on a local process pool or a Dask cluster, and print detection, "
        "isolation, wrong and missed corrections, healthy false detections, times, residual error and engine "
        "outcome per family (docs/campaign.md). With --out every finished run is appended to results.jsonl at "
        "once and a rerun resumes.", width=92)
    p = sub.add_parser(
        "campaign", help="adversarial fault campaign: many seeded scenarios through the UDS, scored per family",
        description=description, epilog=EXAMPLES + "\nfamilies:\n" + fam_help,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=_int_in(1, MAX_RUNS), default=200,
                   help=f"number of scenarios, 1 to {MAX_RUNS} (default 200)")
    p.add_argument("--seed", type=_int_in(0, 2**32 - 1), default=0, help="seed of the draw, 0 to 2**32-1 (default 0)")
    p.add_argument("--families", type=_families, default=None,
                   help="comma-separated families to draw (default: every family this dftwin supports)")
    p.add_argument("--workers", type=_int_in(1, MAX_WORKERS), default=2,
                   help=f"local worker processes, 1 to {MAX_WORKERS} (default 2)")
    p.add_argument("--scheduler", type=_scheduler, default=None, metavar="ADDRESS",
                   help='Dask distributed scheduler, e.g. tcp://10.0.0.5:8786 (needs "dftwin[distributed]")')
    p.add_argument("--duration-scale", type=_float_in(0.05, 1.0), default=1.0,
                   help="factor on run durations and fault timings, 0.05 to 1 (default 1)")
    p.add_argument("--healthy-fraction", type=_float_in(0.0, 1.0), default=None,
                   help="share of all-healthy runs, 0 to 1 (default: their turn like every family)")
    p.add_argument("--out", default=None,
                   help="folder for results.jsonl and campaign.json; holding an earlier campaign's results.jsonl, "
                        "the campaign resumes from it")
    p.add_argument("--force", action="store_true",
                   help="start afresh in a non-empty --out (replaces results.jsonl and campaign.json, keeps the rest)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_campaign)


#: Largest --runs and --workers accepted.
MAX_RUNS, MAX_WORKERS = 100_000, 64


def _int_in(lo: int, hi: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer; allowed: {lo} to {hi}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is out of range; allowed: {lo} to {hi}")
        return v
    return parse


def _float_in(lo: float, hi: float):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed: {lo:g} to {hi:g}") from None
        if not lo <= v <= hi:  # NaN fails too
            raise argparse.ArgumentTypeError(f"{text} is out of range; allowed: {lo:g} to {hi:g}")
        return v
    return parse


def _families(text: str) -> list[str]:
    from .draw import available_families

    avail = available_families()
    fams = [f.strip() for f in text.split(",") if f.strip()]
    if not fams:
        raise argparse.ArgumentTypeError(f"empty; allowed: a comma-separated list of {', '.join(avail)}")
    for f in fams:
        if f not in avail:
            raise argparse.ArgumentTypeError(f"{f!r} is not a family this dftwin can run; allowed: {', '.join(avail)}")
    return fams


def _scheduler(text: str) -> str:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise argparse.ArgumentTypeError('dask distributed is not installed; allowed: install "dftwin[distributed]", '
                                         "or omit --scheduler for the local process pool") from None
    if not text.strip():
        raise argparse.ArgumentTypeError("empty; allowed: a scheduler address such as tcp://host:8786")
    return text.strip()


def _out_dir(args) -> tuple[Path | None, bool]:
    """The checked output folder and whether to resume (an earlier results.jsonl there, no --force)."""
    if not args.out:
        return None, False
    from ..outpath import check_out_dir

    out = Path(args.out)
    resume = not args.force and (out / RESULTS_FILE).is_file()
    check_out_dir(out, force=args.force or resume, owned=(RESULTS_FILE, CAMPAIGN_FILE))
    return out, resume


def write_campaign_json(path: str | Path, sc: dict, rows: list[dict], meta: dict) -> None:
    """Write ``campaign.json`` atomically: the per-family table, the run settings and every result row."""
    from ..outpath import atomic_write_text
    from ..uds.recorder import round_times, to_jsonable
    from .score import LEGEND

    doc = round_times(to_jsonable({"score": sc, "meta": meta, "legend": " ".join(LEGEND), "runs": rows}))
    atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def cmd_campaign(args: argparse.Namespace) -> int:
    """Run ``dftwin campaign``; returns the exit status."""
    from .. import campaign as pkg
    from ..ddmodel.default import load_default_model
    from ..engines import active

    out, resume = _out_dir(args)  # checked before any work
    cases = pkg.draw_cases(args.runs, seed=args.seed, families=args.families, duration_scale=args.duration_scale,
                           healthy_fraction=args.healthy_fraction)
    load_default_model()  # build or check the model once, before the workers start
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if resume:
            print(f"resuming from {out / RESULTS_FILE}")
    t0 = time.perf_counter()
    rows = pkg.run_campaign(cases, workers=args.workers, scheduler=args.scheduler,
                            results_path=(out / RESULTS_FILE) if out else None, resume=resume,
                            progress=not args.no_progress, engine=active())
    wall = time.perf_counter() - t0
    sc = pkg.score(rows)
    print(pkg.format_score(sc))
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local worker(s)"
    print(f"wall time {wall:.0f} s for {len(rows)} runs on {where}")
    if out is not None:
        meta = {"runs": args.runs, "seed": args.seed, "families": args.families, "duration_scale": args.duration_scale,
                "healthy_fraction": args.healthy_fraction, "workers": args.workers, "scheduler": args.scheduler,
                "wall_time_s": round(wall, 1), "resumed": resume, "engine": active().name}
        write_campaign_json(out / CAMPAIGN_FILE, sc, rows, meta)
        print(f"wrote {out / CAMPAIGN_FILE} and {out / RESULTS_FILE}")
    return 0
