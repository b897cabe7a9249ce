"""The live data files: the monitor tag map, the Modbus register map and its word coding."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dftwin.errors import DftwinInputError
from dftwin.live.modbus import decode, encode, load_register_map
from dftwin.live.nodes import EDS_INPUTS, load_node_map, load_tag_map
from dftwin.signals import CONDITIONS, SENSORS


def test_builtin_tag_map_names_every_eds_input_and_the_closed_loop_nodes():
    tm = load_tag_map()
    assert set(tm.readings) == set(EDS_INPUTS)
    assert set(tm.conditions) == set(CONDITIONS)
    assert set(tm.correction_factor) == set(SENSORS)
    assert tm.ewg_imposed == load_node_map()["inputs"]["ewg_imposed"]
    nodes = load_node_map()["nodes"]
    assert tm.time == nodes["time"] and tm.heartbeat == nodes["heartbeat"]


def test_bad_tag_map_is_one_line_naming_file_and_field(tmp_path):
    p = tmp_path / "map.toml"
    p.write_text('[tagmap]\nnamespace = "urn:x"\n[clock]\ntime = "T"\n[readings]\nengine_sped = "X"\n')
    with pytest.raises(DftwinInputError, match=r"map\.toml: \[readings\] 'engine_sped'"):
        load_tag_map(p)
    p.write_text('[tagmap]\nnamespace = "urn:x"\n[clock]\ntime = "T"\n[readings]\n[stale]\ntimeout = 0\n')
    with pytest.raises(DftwinInputError, match=r"\[stale\] timeout"):
        load_tag_map(p)


def test_register_map_units_agree_with_signals_and_do_not_overlap():
    rm = load_register_map()  # raises on overlap or a unit other than data/signals.toml's
    assert rm["word_order"] in ("big", "little")
    assert "engine_speed" in rm["registers"]


@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, width=32), st.sampled_from(["big", "little"]))
def test_float32_words_round_trip(x, order):
    assert decode(encode(x, "float32", 1.0, order), "float32", 1.0, order) == x


@given(st.floats(min_value=0.0, max_value=600.0), st.sampled_from([1.0, 10.0, 100.0]))
def test_scaled_uint16_resolution_is_one_over_scale(x, scale):
    y = decode(encode(x, "uint16", scale, "big"), "uint16", scale, "big")
    assert abs(y - min(x, 0xFFFF / scale)) <= 0.5 / scale + 1e-12


def test_int16_saturates_and_nan_is_zero():
    assert decode(encode(-1e9, "int16", 1.0, "big"), "int16", 1.0, "big") == -32768
    assert decode(encode(math.nan, "int16", 1.0, "big"), "int16", 1.0, "big") == 0


@pytest.mark.parametrize("argv, needle", [
    (["monitor", "opc.tcp://127.0.0.1:1", "--security", "Basic128Rsa15,Sign"], "--security 'Basic128Rsa15,Sign'"),
    (["monitor", "opc.tcp://127.0.0.1:1", "--certificate", "nope.der"], "--certificate and --private-key go together"),
    (["monitor", "opc.tcp://127.0.0.1:1", "--closed-loop"], "--closed-loop: the writes need --user"),
    (["monitor", "opc.tcp://127.0.0.1:1", "--publish", "opc.tcp://host"], "--publish 'opc.tcp://host'"),
    (["monitor", "opc.tcp://127.0.0.1:1", "--password-file", "pw"], "--password-file: goes with --user"),
    (["serve-engine", "--security", "Basic256Sha256,Encrypt"], "--security 'Basic256Sha256,Encrypt'"),
    (["serve-engine", "--user", "op", "--password-file", "missing-file"], "--password-file missing-file: cannot read it"),
    (["serve-engine", "--trust-certificate", "missing.der"], "--trust-certificate missing.der: no such file"),
])
def test_live_cli_security_options_one_line_exit_2(argv, needle, capsys, monkeypatch, tmp_path):
    pytest.importorskip("asyncua")
    from dftwin.live.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DFTWIN_OPCUA_PASSWORD", raising=False)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
