"""Every run leaves a complete record: SIGINT, SIGTERM and crashes on a real `dftwin simulate`.

The run is a long scenario (3000 s of engine time) with a speed sensor gain at 10 s (detected
and corrected by the UDS at ~16 s) and a charge-air temperature offset at 40 s (an AMS alarm at
50 s). The signal is sent once events.jsonl shows the alarm, so the summary must hold the
alarm, the detections, the corrections, the messages and the final values known at the stop.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dftwin.cli import main

SCENARIO = """\
name = "signal-test"
duration = 3000.0

[operating_point]
mode = "diesel"
load = 100.0

[uds]
enabled = true

[[faults]]
signal = "engine_speed"
kind = "gain"
value = 1.05
start = 10.0

[[faults]]
signal = "charge_air_temperature"
kind = "offset"
value = 30.0
start = 40.0
"""


def _events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    out = []
    for line in lines:
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:  # a line being written right now
            break
    return out


def _check_record(out: Path, reason: str) -> dict:
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] is False
    assert s["reason"] == reason
    ev = _events(out / "events.jsonl")
    kinds = {(e["source"], e["kind"]) for e in ev}
    assert ("EDS", "detection") in kinds and ("UDS", "correction") in kinds and ("AMS", "alarm") in kinds
    # everything events.jsonl knows is in the summary too
    assert len(s["detections"]) == sum(1 for e in ev if e["kind"] == "detection") >= 2
    assert len(s["corrections"]) == sum(1 for e in ev if e["source"] == "UDS" and e["kind"] == "correction") >= 1
    assert any(a["signal"] == "charge_air_temperature" for a in s["alarms"])
    assert s["messages"]
    for key in ("final", "final_measured", "final_corrected"):
        assert s[key] and all(v is not None for v in s[key].values()), key
    assert 50.0 <= s["stopped_at"] < 3000.0
    assert s["stopped_at"] == round(s["stopped_at"], 6)
    # the time series is readable and reaches the stop
    t = pq.read_table(out / "timeseries.parquet")
    times = t.column("time").to_numpy()
    assert times[0] == 0.0 and s["stopped_at"] - 0.2 <= times[-1] <= s["stopped_at"] + 1e-9
    assert t.num_rows == len(times) >= 500  # 10 Hz rows from 0 s to a stop at >= 50 s (the alarm)
    assert t.schema.field("engine_speed").metadata[b"unit"] == b"rpm"
    # no temporary file left
    assert sorted(p.name for p in out.iterdir()) == ["events.jsonl", "summary.json", "timeseries.parquet"]
    return s


@pytest.mark.parametrize("sig, code, reason", [
    (signal.SIGINT, 130, "interrupted by user (Ctrl-C)"),
    (signal.SIGTERM, 143, "terminated by SIGTERM"),
], ids=["SIGINT", "SIGTERM"])
def test_signal_leaves_a_complete_record(tmp_path, sig, code, reason):
    sc = tmp_path / "sig.toml"
    sc.write_text(SCENARIO)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "dftwin.cli", "simulate", str(sc), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 240.0
        while not any(e.get("source") == "AMS" and e.get("kind") == "alarm" for e in _events(out / "events.jsonl")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run did not reach its alarm in time"
            time.sleep(0.05)
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    last = stderr.strip().splitlines()[-1]
    assert "completed false" in last and str(out) in last, last
    _check_record(out, reason)


def test_crash_mid_run_leaves_a_complete_record(tmp_path, monkeypatch, capsys):
    """Any exception inside the loop: the record is written, then one line, exit 1 (a bug, not a user error)."""
    from dftwin.twin import EngineTwin

    step = EngineTwin.step

    def failing_step(self, *a, **k):
        if self.time > 60.0:
            raise FloatingPointError("solver diverged")
        return step(self, *a, **k)

    monkeypatch.setattr(EngineTwin, "step", failing_step)
    sc = tmp_path / "sig.toml"
    sc.write_text(SCENARIO)
    out = tmp_path / "run"
    assert main(["simulate", str(sc), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "FloatingPointError: solver diverged" in err[0]
    s = _check_record(out, "FloatingPointError: solver diverged")
    assert 60.0 <= s["stopped_at"] <= 60.1


def test_disk_full_mid_run_is_one_line(tmp_path, monkeypatch, capsys):
    """An OSError while writing (disk full) ends with exit 2 and one line naming the file."""
    import dftwin.uds.recorder as recorder

    def full(self):
        raise OSError(28, "No space left on device", str(self.timeseries_path))

    monkeypatch.setattr(recorder.Recorder, "flush_timeseries", full)
    sc = tmp_path / "s.toml"
    sc.write_text('duration = 2.0\n[operating_point]\nmode = "gas"\nload = 50.0\n')
    assert main(["simulate", str(sc), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("dftwin simulate: error:") and "No space left on device" in err[0]
    assert "timeseries.parquet" in err[0]
    s = json.loads((tmp_path / "o" / "summary.json").read_text())  # the small summary still made it
    assert s["completed"] is True and "No space left" in s["timeseries_error"]
