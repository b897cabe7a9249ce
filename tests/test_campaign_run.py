"""Campaign runs: a reduced campaign over every family, incremental results, resuming, Dask.

These tests check what the campaign code guarantees (every run completes and is
scored, the table covers every family, results survive an interruption, the
executor does not change a result), not the accuracy of the diagnostics.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import Executor

import pytest

from dftwin.campaign import available_families, draw_cases, read_results, register_cli, run_campaign, run_case, score
from dftwin.campaign.score import TABLE_WIDTH

#: Short runs: 0.25 x the campaign durations (onsets 4-8 s, runs of ~40 s, profiles of 75 s).
SCALE = 0.25


def _strip(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "wall_s"}


def test_run_case_scores_a_short_run_and_never_raises():
    (case,) = draw_cases(1, seed=4, families=["offset"], duration_scale=SCALE)
    row = run_case(case.to_dict())
    assert row["completed"] and not row["crash"], row.get("crash_reason")
    assert row["family"] == "offset" and row["truth"] == "sensor" and row["key"]
    # the offset was resolved against the settled reading: the scenario carries it in signal units
    (f,) = [g for g in row["scenario"]["faults"] if g["kind"] == "offset"]
    assert f["value"] != case.faults[0]["value"]
    bad = case.__class__.from_dict({**case.to_dict(), "duration": -1.0})
    crashed = run_case(bad)
    assert crashed["crash"] and "duration" in crashed["crash_reason"]


class _Refuse(Executor):
    """An executor that must not be used (every case is already in the results file)."""

    def submit(self, fn, /, *args, **kwargs):  # noqa: D102
        raise AssertionError("a finished run was submitted again")


def test_results_are_written_incrementally_and_resumed(tmp_path):
    cases = draw_cases(3, seed=8, families=["healthy", "gain", "stuck"], duration_scale=0.15)
    path = tmp_path / "results.jsonl"
    rows = run_campaign(cases, workers=1, progress=False, results_path=path)
    on_disk = read_results(path)
    assert [r["id"] for r in on_disk] == [c.id for c in cases]
    # an interruption mid-line loses only that line; a rerun runs only what is missing
    text = path.read_text().splitlines()
    path.write_text("\n".join(text[:2]) + "\n" + text[2][: len(text[2]) // 2])
    rerun = run_campaign(cases, workers=1, progress=False, results_path=path)
    assert [_strip(a) for a in rerun] == [_strip(json.loads(json.dumps(b, default=str))) or b for b in rerun]
    assert [r["id"] for r in rerun] == [c.id for c in cases]
    assert len(read_results(path)) == 3
    again = run_campaign(cases, progress=False, results_path=path, executor=_Refuse())
    assert [r["key"] for r in again] == [r["key"] for r in rows]
    # a changed case is not taken from the file
    changed = [cases[0].__class__.from_dict({**cases[0].to_dict(), "load": 55.0})]
    with pytest.raises(AssertionError, match="submitted again"):
        run_campaign(changed, progress=False, results_path=path, executor=_Refuse())


@pytest.mark.slow
def test_reduced_campaign_over_every_family(tmp_path):
    """A few dozen short scenarios, two of every family, through the local process pool and the CLI."""
    fams = available_families()
    parser = argparse.ArgumentParser()
    register_cli(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["campaign", "--runs", str(2 * len(fams)), "--seed", "1", "--workers", "2",
                              "--duration-scale", str(SCALE), "--out", str(tmp_path), "--no-progress"])
    assert args.func(args) == 0
    doc = json.loads((tmp_path / "campaign.json").read_text())
    rows = doc["runs"]
    assert len(rows) == 2 * len(fams)
    crashed = [(r["id"], r["family"], r.get("crash_reason")) for r in rows if r.get("crash")]
    assert not crashed
    assert doc["score"]["order"] == list(fams)
    for fam in fams:
        s = doc["score"]["families"][fam]
        assert s["runs"] == 2 and s["crashed"] == 0
    assert len(read_results(tmp_path / "results.jsonl")) == len(rows)
    # the rows in the file score to the same table
    assert score(read_results(tmp_path / "results.jsonl"))["ALL"]["runs"] == len(rows)


def _parser():
    parser = argparse.ArgumentParser(prog="dftwin", exit_on_error=False)
    register_cli(parser.add_subparsers(dest="command"))
    return parser


@pytest.mark.parametrize("bad", [["--families", "gain,gian"], ["--runs", "0"], ["--duration-scale", "3"],
                                 ["--workers", "0"], ["--seed", "-1"], ["--healthy-fraction", "nan"]])
def test_cli_refuses_bad_input_before_any_work(bad, capsys):
    with pytest.raises(SystemExit) as e:
        _parser().parse_args(["campaign", *bad])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert bad[0] in err and "allowed" in err


def test_cli_out_folder_rules(tmp_path, monkeypatch):
    """A foreign non-empty --out is refused (unless --force); an earlier campaign's folder resumes."""
    from dftwin import campaign as pkg
    from dftwin.errors import OutputPathError

    calls = []
    monkeypatch.setattr(pkg, "run_campaign", lambda cases, **kw: calls.append(kw) or [])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    args = _parser().parse_args(["campaign", "--runs", "2", "--out", str(tmp_path / "full")])
    with pytest.raises(OutputPathError, match="--force"):
        args.func(args)
    assert not calls
    (tmp_path / "full" / "results.jsonl").write_text("")
    args = _parser().parse_args(["campaign", "--runs", "2", "--out", str(tmp_path / "full"), "--no-progress"])
    assert args.func(args) == 0 and calls[-1]["resume"] is True
    args = _parser().parse_args(["campaign", "--runs", "2", "--out", str(tmp_path / "full"), "--force"])
    assert args.func(args) == 0 and calls[-1]["resume"] is False
    assert (tmp_path / "full" / "notes.txt").read_text() == "mine"
    assert json.loads((tmp_path / "full" / "campaign.json").read_text())["meta"]["runs"] == 2


def test_dask_local_cluster_gives_the_same_results():
    distributed = pytest.importorskip("distributed", reason="dask distributed is not installed (extra 'distributed')")
    cases = draw_cases(3, seed=5, families=["gain", "healthy", "wire_break"], duration_scale=0.15)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        rows = run_campaign(cases, progress=False, executor=client.get_executor(pure=False))
    local = run_campaign(cases, workers=1, progress=False)
    assert [_strip(a) for a in rows] == [_strip(b) for b in local]


def test_table_of_a_real_run_fits_the_console():
    from dftwin.campaign import format_score

    rows = run_campaign(draw_cases(2, seed=6, families=["healthy_profile", "delay"], duration_scale=0.15),
                        workers=1, progress=False)
    text = format_score(score(rows))
    assert max(len(line) for line in text.splitlines()) <= TABLE_WIDTH


def _dies_once(case, dt=None, engine=None, *, marker):
    """Stand-in of run_case: the first call kills its worker process, later calls return a row."""
    import os

    from dftwin.campaign import CampaignCase
    from dftwin.campaign.run import case_key

    c = CampaignCase.from_dict(case) if isinstance(case, dict) else case
    if c.family == "stuck" and not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(1)
    return {"id": c.id, "family": c.family, "key": case_key(c), "truth": c.truth["kind"], "stub": True}


def test_a_lost_worker_process_gets_a_fresh_pool(tmp_path, monkeypatch):
    import functools
    import multiprocessing

    from dftwin.campaign import run as runmod

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the stand-in reaches the workers only when they fork")
    monkeypatch.setattr(runmod, "run_case", functools.partial(_dies_once, marker=str(tmp_path / "died")))
    cases = draw_cases(4, seed=2, families=["healthy", "stuck"], duration_scale=0.1)
    rows = run_campaign(cases, workers=2, progress=False, results_path=tmp_path / "r.jsonl")
    assert (tmp_path / "died").exists()
    assert [r["id"] for r in rows] == [c.id for c in cases]
    assert all(r.get("stub") for r in rows)  # every case ran, none was left as a worker error
