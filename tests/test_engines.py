"""Engines as data sets (dftwin.engines): resolution, errors, the 6L50DF, the propeller law.

The 6L50DF is the 9L50DF's cylinder six times with its gas path scaled by 6/9
(data/engines/6L50DF/engine.toml): per-cylinder (intensive) quantities must come out as the
9L50DF's, extensive ones x 6/9, and its rated power must be the product guide's 5 850 kW.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from dftwin.engines import DEFAULT, ENV, FILES, EngineDataSet, active, resolve, shipped_names, using
from dftwin.errors import DftwinInputError

ROOT = Path(__file__).resolve().parents[1]
PROPELLER_EXAMPLE = ROOT / "examples" / "propeller_law_speed_gain_diesel.toml"


# ---------------------------------------------------------------- resolution
def test_shipped_engines_default_first():
    names = shipped_names()
    assert names[0] == DEFAULT == "9L50DF"
    assert "6L50DF" in names


@pytest.mark.parametrize("text", ["6L50DF", "6l50df", "6L50Df"])
def test_shipped_names_are_case_insensitive(text):
    ds = resolve(text)
    assert isinstance(ds, EngineDataSet) and ds.name == "6L50DF" and ds.shipped


def test_every_file_of_a_shipped_data_set_exists():
    for name in shipped_names():
        ds = resolve(name)
        for kind in FILES:
            p = ds.file(kind)
            if kind == "model":
                assert (p / "model.json").is_file(), f"{name}: no shipped reference model in {p}"
            elif kind == "signatures":
                assert (p / "sensor.json").is_file()
            else:
                assert p.is_file(), (name, kind, p)


def test_default_engine_points_at_the_historic_files():
    ds = resolve(DEFAULT)
    assert ds.spec.name == "engine_9l50df.toml" and ds.reference.name == "reference_9l50df.toml"
    assert ds.spec.parent == ds.model.parent  # data/ itself: nothing moved


@pytest.mark.parametrize("bad", ["7L50DF", "9L", "no/such/folder"])
def test_bad_engine_name_lists_the_allowed_values(bad):
    with pytest.raises(DftwinInputError) as exc:
        resolve(bad)
    msg = str(exc.value)
    assert "\n" not in msg and bad in msg and "9L50DF" in msg and "6L50DF" in msg and "allowed" in msg


def test_folder_without_manifest(tmp_path):
    with pytest.raises(DftwinInputError, match="no dataset.toml"):
        resolve(tmp_path)


def _user_data_set(tmp_path: Path, **changes) -> Path:
    """A user data set: a copy of the 6L50DF folder whose shared files point back into the package."""
    src = resolve("6L50DF")
    d = tmp_path / "my6L"
    d.mkdir(parents=True)
    shutil.copy(src.spec, d / "engine.toml")
    shutil.copy(src.reference, d / "reference.toml")
    files = {k: str(src.file(k)) for k in ("ecs", "alarms", "ess", "protection", "thermal", "signatures")}
    files.update(changes.pop("files", {}))
    head = {"name": "my-6L", "load_model": "constant_torque", **changes}
    lines = ["[dataset]"] + [f"{k} = {json.dumps(v)}" for k, v in head.items()] + ["[files]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in files.items()]
    (d / "dataset.toml").write_text("\n".join(lines) + "\n")
    return d


def test_user_data_set_folder(tmp_path):
    d = _user_data_set(tmp_path)
    ds = resolve(d)
    assert ds.name == "my-6L" and not ds.shipped and ds.spec == (d / "engine.toml").resolve()
    assert not (ds.model / "model.json").exists()  # optional: built in the user cache on first use
    with using(d):
        from dftwin.engine.spec import EngineSpec

        assert EngineSpec.load()["engine"]["cylinders"] == 6


def test_user_data_set_errors_name_manifest_and_field(tmp_path):
    d = _user_data_set(tmp_path, load_model="tug")
    with pytest.raises(DftwinInputError, match=r"dataset.toml: \[dataset\] load_model = 'tug'; allowed: constant_torque"):
        resolve(d)
    d2 = _user_data_set(tmp_path / "b", files={"ecs": "nowhere.toml"})
    with pytest.raises(DftwinInputError, match=r"\[files\] ecs = 'nowhere.toml': no such file"):
        resolve(d2)


def test_using_sets_and_restores_the_engine(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert active().name == DEFAULT
    with using("6l50df") as ds:
        assert ds.name == "6L50DF" and os.environ[ENV] == "6L50DF" and active().name == "6L50DF"
    assert ENV not in os.environ and active().name == DEFAULT
    with pytest.raises(DftwinInputError), using("nope"):
        pass  # a bad engine raises before anything changes
    assert ENV not in os.environ


def test_data_file_readers_follow_the_engine_in_force():
    from dftwin.control.protection_config import load_protection_config
    from dftwin.ddmodel.default import data_hash
    from dftwin.engine.spec import EngineSpec
    from dftwin.validation import load_reference

    h9 = data_hash()
    with using("6L50DF"):
        assert EngineSpec.load()["engine"]["rated_power"] == 5850.0
        assert load_reference()["engine"]["rated_power"] == 5850.0
        assert data_hash() != h9
        assert load_protection_config() is load_protection_config()  # cached per file
    assert EngineSpec.load()["engine"]["rated_power"] == 8775.0


# ---------------------------------------------------------------- command line
def _leaf_parsers(parser):
    import argparse

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if parser.get_default("func") is not None:
        yield parser
    for a in subs:
        for child in dict.fromkeys(a.choices.values()):
            yield from _leaf_parsers(child)


def test_every_command_takes_engine():
    from dftwin.cli import build_parser

    leaves = list(_leaf_parsers(build_parser()))
    assert len(leaves) >= 8
    for p in leaves:
        assert "--engine" in p._option_string_actions, p.prog


def test_cli_bad_engine_is_one_line_exit_2(capsys):
    from dftwin.cli import main

    with pytest.raises(SystemExit) as exc:  # argparse refuses its own arguments this way
        main(["steady", "--engine", "7L50DF", "--mode", "gas", "--load", "50"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("dftwin steady: error: argument --engine:")
    assert "9L50DF" in err and "6L50DF" in err


# ---------------------------------------------------------------- engine data file checks
def _spec_text() -> str:
    return resolve(DEFAULT).spec.read_text()


def test_misspelt_key_in_engine_data_file(tmp_path):
    from dftwin.engine.spec import EngineSpec

    f = tmp_path / "engine.toml"
    f.write_text(_spec_text().replace("\ninertia = 14000.0", "\ninertai = 14000.0", 1))
    with pytest.raises(DftwinInputError) as exc:
        EngineSpec.load(f)
    msg = str(exc.value)
    assert msg.startswith(str(f)) and "[engine] inertai: unknown field" in msg and "inertia" in msg


def test_missing_key_in_engine_data_file(tmp_path):
    from dftwin.engine.plant import Plant
    from dftwin.engine.spec import EngineSpec

    text = "\n".join(ln for ln in _spec_text().splitlines() if not ln.startswith("mechanical_efficiency"))
    f = tmp_path / "engine.toml"
    f.write_text(text)
    with pytest.raises(DftwinInputError, match=r"\[turbocharger\] mechanical_efficiency: missing field") as exc:
        Plant(EngineSpec.load(f))
    assert str(exc.value).startswith(str(f))


def test_cli_misspelt_engine_data_file_exit_2(tmp_path, capsys):
    from dftwin.cli import main

    d = _user_data_set(tmp_path)
    (d / "engine.toml").write_text((d / "engine.toml").read_text().replace("\nbore = ", "\nboer = ", 1))
    assert main(["steady", "--engine", str(d), "--mode", "diesel", "--load", "50"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "engine.toml" in err and "boer: unknown field" in err


@pytest.mark.parametrize("kind", ["ecs", "protection", "thermal"])
def test_cli_broken_toml_in_a_user_data_file_exit_2(tmp_path, capsys, kind):
    """A syntax error in any file of a user's data set: one line naming the file, exit 2."""
    from dftwin.cli import main

    bad = tmp_path / f"{kind}.toml"
    bad.write_text("[oops\nx = 1\n")
    d = _user_data_set(tmp_path, files={kind: str(bad)})
    with pytest.raises(SystemExit) as exc:  # checked when --engine is parsed, before any work
        main(["steady", "--engine", str(d), "--mode", "diesel", "--load", "50"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{kind}.toml: line 1" in err and "Traceback" not in err


# ---------------------------------------------------------------- one default
def test_train_ddmodel_restarts_default_is_the_cli_default():
    import inspect

    from dftwin.cli import build_parser
    from dftwin.ddmodel import train_ddmodel
    from dftwin.defaults import DEFAULT_RESTARTS

    assert inspect.signature(train_ddmodel).parameters["restarts"].default == DEFAULT_RESTARTS
    train = next(p for p in _leaf_parsers(build_parser()) if p.prog.endswith(" train"))
    assert train.get_default("restarts") == DEFAULT_RESTARTS


# ---------------------------------------------------------------- the 6L50DF
@pytest.fixture(scope="module")
def both_steady(tmp_path_factory):
    """Settled 9L50DF, shipped 6L50DF, and the 6L50DF scaled now from the 9L50DF's current file by
    tools/scale_engine.py ("scaled": the scaling law, whatever the 9L50DF's calibration)."""
    import importlib.util

    from dftwin import OperatingPoint
    from dftwin.engine.spec import EngineSpec
    from dftwin.twin import steady_state

    spec = importlib.util.spec_from_file_location("scale_engine", ROOT / "tools" / "scale_engine.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    f = tmp_path_factory.mktemp("scaled") / "engine.toml"
    f.write_text(tool.scale_spec(resolve(DEFAULT).spec.read_text(encoding="utf-8")), encoding="utf-8")
    pts = [OperatingPoint(m, l) for m in ("diesel", "gas") for l in (100.0, 50.0)]
    out = {}
    for name in ("9L50DF", "6L50DF"):
        with using(name):
            out[name] = steady_state(pts)
    with using("6L50DF"):
        out["scaled"] = steady_state(pts, spec=EngineSpec.load(f))
    return out


def test_6l_rated_power_and_bmep(both_steady):
    s6, s9 = both_steady["6L50DF"], both_steady["9L50DF"]
    np.testing.assert_allclose(s6["brake_power"][[0, 2]], 5850.0, rtol=5e-3)  # 100 %, both modes
    np.testing.assert_allclose(s6["brake_power"][[1, 3]], 2925.0, rtol=5e-3)
    np.testing.assert_allclose(s6["bmep"], s9["bmep"], rtol=0.03)
    assert np.all(np.asarray(s6["converged"], bool))


def test_6l_same_cylinder_scaled_gas_path(both_steady):
    """The scaling law: the same cylinder gives the same intensive quantities, flows x 6/9."""
    s6, s9 = both_steady["scaled"], both_steady["9L50DF"]
    for k in ("max_cylinder_pressure", "charge_air_pressure", "turbine_inlet_temperature", "lambda", "bsfc", "bsec"):
        np.testing.assert_allclose(s6[k], s9[k], rtol=0.01, err_msg=k)
    np.testing.assert_allclose(s6["charge_air_mass_flow"] / s9["charge_air_mass_flow"], 6 / 9, rtol=0.01)
    # the same tip speed on a smaller wheel: the turbocharger turns sqrt(9/6) faster
    np.testing.assert_allclose(s6["turbocharger_speed"] / s9["turbocharger_speed"], (9 / 6) ** 0.5, rtol=0.01)


def test_shipped_6l_is_the_scaled_9l(both_steady):
    """The shipped 6L50DF files are tools/scale_engine.py's output for the 9L50DF's current
    calibration; if not, run it and rebuild the 6L50DF model (docs/twin.md, Engines)."""
    for k in ("brake_power", "max_cylinder_pressure", "charge_air_pressure", "bsfc", "bsec", "charge_air_mass_flow"):
        np.testing.assert_allclose(both_steady["6L50DF"][k], both_steady["scaled"][k], rtol=0.01, err_msg=k)


def test_6l_validates_against_its_reference():
    from dftwin.validation import validation_table

    df = validation_table("6L50DF")
    bad = df[~df["ok"]]
    assert bad.empty, bad[["mode", "load", "quantity", "twin", "low", "high"]].to_string()
    assert df.loc[(df["quantity"] == "brake_power") & (df["load"] == 100.0), "reference"].eq(5850.0).all()


def test_6l_ships_its_own_reference_model():
    from dftwin.ddmodel.default import _matches, load_default_model

    with using("6L50DF") as ds:
        assert _matches(ds.model), "the 6L50DF model was trained on other engine data than shipped"
        model = load_default_model()
        assert model.training.get("engine") == "6L50DF"
        metrics = json.loads((ds.model / "metrics.json").read_text())
    # held-out error of the shipped model over 25-100 % load [%], against the shipped models' target
    # (docs/ddmodel.md, issue 14: max <= 0.5 % per parameter; NOx, the steepest, about 1 %: the
    # 9L50DF's model reaches 1.00 %, so 1.1 % here)
    worst = {(p, m): v["max_pct_25_100"] for p, per_mode in metrics.items() if isinstance(per_mode, dict)
             for m, v in per_mode.items() if isinstance(v, dict) and "max_pct_25_100" in v}
    assert len(worst) > 20
    for (p, m), e in worst.items():
        assert e <= (1.1 if p == "nox" else 0.5), (p, m, e)


@pytest.mark.slow
def test_cli_case_u1_on_the_6l(tmp_path):
    from dftwin.cli import main

    out = tmp_path / "u1-6l"
    assert main(["case", "U-1", "--engine", "6L50DF", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["engine"] == "6L50DF" and s["completed"]
    assert abs(s["final"]["brake_power"] / 5850.0 - 1) < 0.01  # UDS restores the rated power
    signals = {d["signal"] for d in s["detections"]}
    assert "engine_speed" in signals


@pytest.mark.slow
def test_cli_validate_on_the_6l_passes(capsys):
    from dftwin.cli import main

    assert main(["validate", "--engine", "6l50df"]) == 0
    assert "6L50DF" in capsys.readouterr().out


# ---------------------------------------------------------------- propeller law (9L50DF)
def test_scenario_load_model_key():
    from dftwin.errors import ScenarioError
    from dftwin.scenario import load_scenario, scenario_from_dict

    sc = load_scenario(PROPELLER_EXAMPLE)
    assert sc.load_model == "propeller"
    assert scenario_from_dict(sc.to_dict()).load_model == "propeller"
    base = {"duration": 10, "operating_point": {"mode": "diesel", "load": 50}}
    assert scenario_from_dict(base).load_model is None
    with pytest.raises(ScenarioError, match=r'load_model: "propellor" is not a load model; did you mean "propeller"'):
        scenario_from_dict({**base, "load_model": "propellor"})


def _speed_gain_run(load_model: str | None):
    from dftwin.api import make_scenario
    from dftwin.uds.simulation import run_scenario

    changes = {} if load_model is None else {"load_model": load_model}
    sc = make_scenario(PROPELLER_EXAMPLE, duration=35.0, uds=False, **changes)
    return run_scenario(sc, None, show_progress=False, engine="9L50DF")


def test_propeller_law_power_falls_with_the_cube_of_speed():
    """Speed pickup +5 %, UDS off: the true speed settles at 1/1.05; the power follows the load law."""
    res = _speed_gain_run("propeller")
    df = res.to_pandas()
    p0 = float(df["brake_power"].iloc[:40].mean())  # before the fault (10 s)
    s = res.summary
    assert s["load_model"] == "propeller"
    np.testing.assert_allclose(s["final"]["engine_speed"], 514.0 / 1.05, rtol=2e-3)
    np.testing.assert_allclose(s["final"]["brake_power"] / p0, (1 / 1.05) ** 3, rtol=0.01)
    ct = _speed_gain_run("constant_torque")
    np.testing.assert_allclose(ct.summary["final"]["brake_power"] / p0, 1 / 1.05, rtol=0.01)


def test_propeller_scenario_with_uds_makes_no_wrong_correction():
    from dftwin.ddmodel.default import load_default_model
    from dftwin.scenario import load_scenario
    from dftwin.uds.simulation import run_scenario

    res = run_scenario(load_scenario(PROPELLER_EXAMPLE), None, model=load_default_model(), show_progress=False)
    s = res.summary
    assert s["load_model"] == "propeller" and s["completed"]
    assert s["corrections"] == [] and s["correction_factors"] == {}
    assert s["alarms"] == []
