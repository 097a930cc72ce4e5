"""stlc.check, Spec.load and Spec.parse: diagnostics with codes and positions."""

import pathlib

import pytest

import stlc

GOOD = """period 60 s;
input u : kW in [0, 26.5];
output y : degC in [0, 100];
spec warm = always[0 s, 10 min] (y >= 40 degC);
"""


def test_check_text_lists_warnings_with_positions():
    diags = stlc.check("period 1 s;\noutput x;\nspec a = x > 1;")
    assert [d.code for d in diags] == ["stlc::lint::strict_inequality"]
    d = diags[0]
    assert d.severity == "warning"
    assert (d.line, d.column) == (3, 10)
    assert "strict inequality" in d.message


def test_check_clean_spec_has_no_diagnostics():
    assert stlc.check(GOOD) == []


def test_check_file_and_pathlike(root: pathlib.Path, tmp_path: pathlib.Path):
    path = tmp_path / "bad.stl"
    path.write_text("period 60 s;\noutput y : degC;\nspec s = always[0 s, 1 min] (z >= 1);\n")
    for arg in (path, str(path)):
        diags = stlc.check(arg)
        errors = [d for d in diags if d.severity == "error"]
        assert errors, diags
        assert errors[0].code == "stlc::check::unknown_name"
        assert errors[0].file == str(path)
        assert errors[0].line == 3
    assert stlc.check(root / "specs" / "warm_water.stl") == []


def test_spec_load_and_parse(root: pathlib.Path):
    spec = stlc.Spec.load(root / "specs" / "warm_water.stl")
    assert spec.period == 60.0
    assert spec.requirements == ["phi1", "phi2"]
    assert ("u", "input") in spec.signals
    spec = stlc.Spec.parse(GOOD, name="room.stl")
    assert spec.requirements == ["warm"]


def test_params_override():
    text = "period 1 s;\noutput x in [0, 10];\nparam lo = 2;\nspec a = always[0 s, 1 s] (x >= lo);"
    spec = stlc.Spec.parse(text, params={"lo": 5.0})
    assert not spec.monitor({"x": [4.0, 4.0]})["a"].satisfied
    assert stlc.Spec.parse(text).monitor({"x": [4.0, 4.0]})["a"].satisfied
