"""Log readers and alignment on small hand-written exports: timestamps, units, gaps, bad data."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from dftwin.logs.align import align, asof
from dftwin.logs.readers import LogFileError, read_log
from dftwin.logs.tagmap import tagmap_from_dict

MAP = {
    "timestamp": {"columns": ["Date", "Time"], "format": "%d.%m.%Y %H:%M:%S", "timezone": "Europe/Oslo"},
    "constants": {"mode": {"value": "diesel", "source": "test"}},
    "channels": [
        {"column": "LOAD", "signal": "load", "unit": "%"},
        {"column": "SPEED", "signal": "engine_speed", "unit": "rpm"},
        {"column": "CA_P", "signal": "charge_air_pressure", "unit": "kPa", "pressure": "gauge"},
        {"column": "EXH_T", "signal": "turbine_inlet_temperature", "unit": "degC", "update_cycle": 2.0,
         "timestamp": "EXH_TS"},
    ],
}


def _map(**over):
    d = json.loads(json.dumps(MAP))
    d.update(over)
    return tagmap_from_dict(d, "map.toml")


def _csv(tmp_path, rows, header="Date,Time,LOAD,SPEED,CA_P,EXH_T,EXH_TS", name="log.csv"):
    p = tmp_path / name
    p.write_text(header + "\n" + "\n".join(rows) + "\n")
    return p


ROWS = [
    "02.03.2026,08:00:00,75.0,514.0,200.0,450.0,02.03.2026 08:00:00",
    "02.03.2026,08:00:01,75.0,514.1,201.0,,",
    "02.03.2026,08:00:02,75.0,513.9,Bad,451.0,02.03.2026 08:00:02",
    "02.03.2026,08:00:03,75.0,514.0,200.0,,",
    "02.03.2026,08:00:07,75.0,514.0,200.0,452.0,02.03.2026 08:00:06",
    "02.03.2026,08:00:08,75.0,514.0,200.0,,",
]


def test_local_day_first_time_units_and_per_channel_stamps(tmp_path):
    raw = read_log(_csv(tmp_path, ROWS), _map())
    sp = raw.channels["engine_speed"]
    # 08:00 in Oslo in March (CET) is 07:00 UTC
    assert pd.Timestamp(sp.time[0], unit="s", tz="UTC") == pd.Timestamp("2026-03-02 07:00:00", tz="UTC")
    ca = raw.channels["charge_air_pressure"]
    assert ca.value[0] == pytest.approx(2.0 + 1.01325)
    assert ca.bad.tolist() == [False, False, True, False, False, False]  # "Bad" is a bad sample, not a gap
    ex = raw.channels["turbine_inlet_temperature"]
    assert ex.time.size == 3 and ex.value[0] == pytest.approx(723.15)
    assert ex.time[2] - ex.time[0] == pytest.approx(6.0)  # its own stamps, not the row's


def test_align_asof_with_staleness_keeps_gaps(tmp_path):
    m = _map()
    a = align(read_log(_csv(tmp_path, ROWS), m), m, interval=1.0)
    sp = a.values["engine_speed"]
    # the grid spans what every channel covers: the 2 s channel ends at 08:00:06
    assert a.time.tolist() == [0, 1, 2, 3, 4, 5, 6]
    # 1 s channel, staleness 1.5 s: :04 takes :03; :05 and :06 have no fresh sample (the logger stopped)
    assert np.isnan(sp[5:7]).all() and np.isfinite(sp[:5]).all()
    # the 2 s channel is as-of joined within 3 s: :01 takes :00, :05 takes :02 (3 s old), :06 its own
    ex = a.values["turbine_inlet_temperature"]
    assert np.isfinite(ex).all() and ex[1] == pytest.approx(723.15) and ex[6] == pytest.approx(725.15)
    assert a.bad["charge_air_pressure"][2] and np.isnan(a.values["charge_air_pressure"][2])
    q = a.quality["engine_speed"]
    assert q["longest_gap_s"] == 2.0 and q["coverage"] == pytest.approx(5 / 7)


def test_asof_never_fills_beyond_staleness():
    t = np.array([0.0, 1.0, 10.0])
    v = np.array([1.0, 2.0, 3.0])
    out, idx = asof(np.arange(12.0), t, v, 1.5)
    assert out[1] == 2.0 and out[2] == 2.0 and np.isnan(out[3:10]).all() and out[10] == 3.0


@pytest.mark.parametrize("rows, words", [
    (ROWS[:2] + [ROWS[0]], "row 3: column 'Date\\+Time'.*out of order"),
    (ROWS[:2] + [ROWS[1]], "row 3: column 'Date\\+Time'.*duplicated"),
    (ROWS[:1] + ["02.03.2026,8 o'clock,75.0,514.0,200.0,,"], "row 2: timestamp"),
])
def test_bad_timestamps_name_the_row(tmp_path, rows, words):
    with pytest.raises(LogFileError, match=words):
        read_log(_csv(tmp_path, rows), _map())


def test_missing_column_is_named(tmp_path):
    p = _csv(tmp_path, [r.replace(",200.0", "", 1) for r in ROWS[:1]], header="Date,Time,LOAD,SPEED,EXH_T,EXH_TS")
    with pytest.raises(LogFileError, match="mapped column 'CA_P' not in the file"):
        read_log(p, _map())


def test_corrupt_csv_and_parquet(tmp_path):
    p = _csv(tmp_path, ROWS[:2] + ['02.03.2026,08:00:02,"75.0,514.0'])
    with pytest.raises(LogFileError, match="log.csv"):
        read_log(p, _map())
    q = tmp_path / "log.parquet"
    q.write_bytes(b"PAR1 this is not parquet")
    with pytest.raises(LogFileError, match="not a readable Parquet"):
        read_log(q, _map())
    with pytest.raises(LogFileError, match="no such log file"):
        read_log(tmp_path / "none.csv", _map())


def test_daylight_saving_ambiguity_is_refused_with_a_hint(tmp_path):
    rows = ["25.10.2026,02:30:00,75.0,514.0,200.0,450.0,25.10.2026 02:30:00"]
    with pytest.raises(LogFileError, match="ambiguous"):
        read_log(_csv(tmp_path, rows), _map())
    m = _map(timestamp={**MAP["timestamp"], "ambiguous": "earliest"})
    raw = read_log(_csv(tmp_path, rows, name="b.csv"), m)
    assert pd.Timestamp(raw.channels["load"].time[0], unit="s", tz="UTC").hour == 0  # 02:30 CEST = 00:30 UTC


def test_parquet_and_chunked_csv_give_the_same_samples(tmp_path):
    m = _map()
    p = _csv(tmp_path, ROWS)
    a = read_log(p, m)
    b = read_log(p, m, chunk_rows=2)  # chunk boundaries inside the data
    df = pd.read_csv(p, dtype=str)
    q = tmp_path / "log.parquet"
    df.to_parquet(q)
    c = read_log(q, m, chunk_rows=4)
    for s in a.channels:
        for other in (b, c):
            np.testing.assert_array_equal(a.channels[s].time, other.channels[s].time)
            np.testing.assert_array_equal(a.channels[s].value, other.channels[s].value)


def test_long_layout_decimal_comma_and_quality(tmp_path):
    d = json.loads(json.dumps(MAP))
    d["timestamp"] = {"columns": ["Timestamp"], "format": "%d.%m.%Y %H:%M:%S,%f", "timezone": "+08:00"}
    d["layout"] = {"kind": "long", "delimiter": ";", "decimal": ",", "tag_column": "Tag", "value_column": "Value",
                   "quality_column": "Q", "good_quality": ["192"]}
    for c in d["channels"]:
        c.pop("timestamp", None)
    m = tagmap_from_dict(d, "long.toml")
    text = "\n".join([
        "Tag;Timestamp;Value;Q",
        "LOAD;02.03.2026 08:00:00,000;75,0;192",
        "SPEED;02.03.2026 08:00:00,000;514,2;192",
        "CA_P;02.03.2026 08:00:00,000;200,5;192",
        "EXH_T;02.03.2026 08:00:00,000;450,0;192",
        "SPEED;02.03.2026 08:00:01,000;514,3;0",
        "SPEED;02.03.2026 08:00:02,000;514,4;192",
    ]) + "\n"
    p = tmp_path / "long.csv"
    p.write_text(text)
    raw = read_log(p, m)
    sp = raw.channels["engine_speed"]
    assert sp.value[0] == pytest.approx(514.2) and np.isnan(sp.value[1]) and sp.bad[1]
    assert pd.Timestamp(sp.time[0], unit="s", tz="UTC").hour == 0  # +08:00
    assert raw.channels["charge_air_pressure"].value[0] == pytest.approx(2.005 + 1.01325)


def test_iso19848_timeseries(tmp_path):
    m = _map()
    doc = {"Package": {"Header": {"ShipID": "IMO1"}, "TimeSeriesData": [{"TabularData": [
        {"DataChannelID": ["LOAD", "SPEED", "CA_P"], "DataSet": [
            {"TimeStamp": "2026-03-02T07:00:00Z", "Value": ["75", "514", "200"]},
            {"TimeStamp": "2026-03-02T07:00:01Z", "Value": ["75", "515", "201"], "Quality": ["0", "0", "8"]}]},
        {"DataChannelID": ["EXH_T"], "DataSet": [{"TimeStamp": "2026-03-02T07:00:00.500Z", "Value": ["450"]}]},
    ]}]}}
    p = tmp_path / "log.json"
    p.write_text(json.dumps(doc))
    raw = read_log(p, m)
    assert raw.channels["engine_speed"].value.tolist() == [514.0, 515.0]
    assert raw.channels["charge_air_pressure"].bad.tolist() == [False, True]
    assert raw.channels["turbine_inlet_temperature"].time[0] % 1 == pytest.approx(0.5)
    doc["Package"]["TimeSeriesData"][0]["TabularData"].pop()
    p.write_text(json.dumps(doc))
    with pytest.raises(LogFileError, match="DataChannelID 'EXH_T' not in the file"):
        read_log(p, m)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1000.0), min_size=1, max_size=40, unique=True),
       st.floats(0.1, 20.0), st.floats(0.5, 5.0))
def test_asof_property_fresh_or_missing(times, staleness, step):
    """Every value the join returns is the latest sample at or before the point and at most `staleness` old."""
    t = np.sort(np.array(times))
    v = np.arange(t.size, dtype=float)
    grid = np.arange(0.0, 1000.0, step)
    out, idx = asof(grid, t, v, staleness)
    for g, o, i in zip(grid, out, idx):
        if i < 0:
            assert np.isnan(o)
            prior = t[t <= g]
            assert prior.size == 0 or g - prior[-1] > staleness - 1e-9
        else:
            assert o == v[i] and t[i] <= g and g - t[i] <= staleness + 1e-9
            assert i == t.size - 1 or t[i + 1] > g


_TOML_MAP = """
[timestamp]
columns = ["Date", "Time"]
format = "%d.%m.%Y %H:%M:%S"
timezone = "Europe/Oslo"
[constants.mode]
value = "diesel"
source = "test"
[[channels]]
column = "LOAD"
signal = "load"
unit = "%"
[[channels]]
column = "SPEED"
signal = "engine_speed"
unit = "{speed_unit}"
"""


def _rows(n, start=0, step=1):
    return [f"02.03.2026,08:{(start + i * step) // 60:02d}:{(start + i * step) % 60:02d},75.0,514.0" for i in range(n)]


@pytest.mark.parametrize("case, rows, speed_unit, words", [
    ("corrupt file", _rows(3)[:2] + ['02.03.2026,08:00:02,"75.0,514.0'], "rpm", r"log.csv: corrupt CSV near data row"),
    ("missing mapped column", None, "rpm", r"log.csv: mapped column 'SPEED' not in the file"),
    ("undeclared unit", _rows(3), "", r"map.toml: channel 'SPEED'.*unit missing"),
    ("unit of the wrong kind", _rows(3), "degC", r"map.toml: channel 'SPEED'.*unit 'degC'"),
    ("out of order", _rows(3) + _rows(1), "rpm", r"log.csv: row 4: column 'Date\+Time'.*out of order"),
    ("duplicated", _rows(3) + _rows(3)[2:], "rpm", r"log.csv: row 4: column 'Date\+Time'.*duplicated"),
    ("no steady window", _rows(20) + [r.replace(",75.0,", ",60.0,") for r in _rows(20, start=20)], "rpm",
     r"log.csv: no steady window: the longest stretch .* is 20 s"),
])
def test_bad_data_exits_2_naming_file_row_or_column(tmp_path, capsys, case, rows, speed_unit, words):
    """``dftwin diagnose`` on bad data: one line naming the file and the row or column, exit 2, nothing written."""
    import re

    from dftwin.cli import main

    (tmp_path / "map.toml").write_text(_TOML_MAP.format(speed_unit=speed_unit))
    p = tmp_path / "log.csv"
    if rows is None:
        p.write_text("Date,Time,LOAD\n" + "\n".join(r.rsplit(",", 1)[0] for r in _rows(40)) + "\n")
    else:
        p.write_text("Date,Time,LOAD,SPEED\n" + "\n".join(rows) + "\n")
    out = tmp_path / "diag"
    code = main(["diagnose", str(p), "--tags", str(tmp_path / "map.toml"), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err.strip()
    assert code == 2, (case, err)
    assert len(err.splitlines()) == 1 and re.search(words, err), (case, err)
    assert not out.exists() or not any(out.iterdir())
