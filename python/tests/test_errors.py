"""Bad input becomes an exception carrying the stable `stlc::` code: a bad spec, wrong array
shapes, NaN in a trace, a wrong model size, bad MPC measurements."""

import numpy as np
import pytest

import stlc

SPEC = "period 1 s;\noutput x in [-10, 10];\nspec phi = always[0 s, 2 s] (x >= 1);\n"


def test_bad_spec_raises_spec_error_with_report_and_diagnostics():
    with pytest.raises(stlc.SpecError) as info:
        stlc.Spec.parse("period 1 s;\noutput x;\nspec phi = always[0 s, 2 s] (y >= 1);\n",
                        name="bad.stl")
    e = info.value
    assert isinstance(e, stlc.StlcError) and isinstance(e, ValueError)
    assert e.code == "stlc::check::unknown_name"
    assert [d.code for d in e.diagnostics] == ["stlc::check::unknown_name"]
    assert e.diagnostics[0].line == 3
    message = str(e)
    assert "`bad.stl` has 1 error(s)" in message
    assert "unknown signal" in message or "`y`" in message
    assert "bad.stl:3:" in message  # the rendered miette report points into the source


def test_missing_file_is_an_io_error(tmp_path):
    with pytest.raises(stlc.SpecError) as info:
        stlc.Spec.load(tmp_path / "nope.stl")
    assert info.value.code == "stlc::io::read_failed"


def test_nan_in_trace():
    spec = stlc.Spec.parse(SPEC)
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"x": np.array([1.0, np.nan, 2.0])})
    assert info.value.code == "stlc::monitor::non_finite_sample"
    assert "signal `x`" in str(info.value)
    assert "sample 1" in str(info.value)


def test_wrong_trace_shape():
    spec = stlc.Spec.parse(SPEC)
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"x": np.zeros((3, 2))})
    assert info.value.code == "stlc::monitor::trace_shape"
    assert "(3, 2)" in str(info.value)


def test_signals_of_different_lengths():
    spec = stlc.Spec.parse("period 1 s;\noutput x;\noutput y;\nspec a = always[0 s, 1 s] (x >= y);")
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"x": [1.0, 2.0], "y": [1.0, 2.0, 3.0]})
    assert info.value.code == "stlc::monitor::length_mismatch"
    assert "`y`" in str(info.value)


def test_missing_signal_and_empty_trace():
    spec = stlc.Spec.parse(SPEC)
    # A trace without the spec's signal names the one missing, not "no samples" (issue 26).
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"z": [1.0]})
    assert info.value.code == "stlc::monitor::missing_signal"
    assert "no column `x`" in str(info.value) and "`z`" in str(info.value)
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"x": []})
    assert info.value.code == "stlc::monitor::empty_trace"
    spec2 = stlc.Spec.parse("period 1 s;\noutput x;\noutput y;\nspec a = always[0 s, 1 s] (x >= y);")
    with pytest.raises(stlc.MonitorError) as info:
        spec2.monitor({"x": [1.0, 2.0]})
    assert info.value.code == "stlc::monitor::missing_signal"


def test_period_mismatch():
    spec = stlc.Spec.parse(SPEC)
    assert spec.monitor({"x": [2.0, 2.0, 2.0]}, period=1.0)["phi"].satisfied
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"x": [2.0, 2.0, 2.0]}, period=0.5)
    assert info.value.code == "stlc::monitor::period_mismatch"


def test_wrong_model_size():
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.eye(2), np.ones((3, 1)), period=1.0)
    assert info.value.code == "stlc::model::shape"
    assert "`b`" in str(info.value).lower() or "B" in str(info.value)
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.eye(2), np.ones((2, 1)), period=1.0, states=["a"])
    assert info.value.code == "stlc::model::shape"
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.ones(3), np.ones((3, 1)), period=1.0)
    assert info.value.code == "stlc::model::shape"
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel([[np.nan]], [[1.0]], period=1.0)
    assert info.value.code == "stlc::model::non_finite"
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel([[1.0]], [[1.0]], period=-1.0)
    assert info.value.code == "stlc::model::period"


ROOM = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 10 min] (t >= 20 degC);
"""


def room_model():
    return stlc.LinearModel([[0.9]], [[0.5]], E=[[0.1]], period=60.0,
                            states=[("t", "degC")], inputs=[("q", "kW")],
                            disturbances=[("t_out", "degC")])


def test_mpc_wrong_state_length_and_nan():
    mpc = stlc.Mpc(stlc.Spec.parse(ROOM), room_model(), horizon=5,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(0, [21.0, 1.0], [5.0])
    assert info.value.code == "stlc::mpc::length"
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(0, [np.nan], [5.0])
    assert info.value.code == "stlc::mpc::non_finite"


def test_mpc_model_that_does_not_bind():
    wrong = stlc.LinearModel([[0.9]], [[0.5]], period=60.0, states=[("temp", "degC")],
                             inputs=[("q", "kW")])
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(stlc.Spec.parse(ROOM), wrong, horizon=5)
    assert info.value.code.startswith("stlc::mpc::")


def test_bad_option_values():
    spec = stlc.Spec.parse(SPEC)
    with pytest.raises(ValueError):
        spec.compile(3, encoding="fuzzy")
    with pytest.raises(ValueError):
        stlc.Mpc(stlc.Spec.parse(ROOM), room_model(), cost={"output": {}})


def test_mpc_forecast_shapes():
    mpc = stlc.Mpc(stlc.Spec.parse(ROOM), room_model(), horizon=5,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(0, [21.0], np.zeros((1, 5, 2)))
    assert info.value.code == "stlc::mpc::length"
    assert "(1, 5, 2)" in str(info.value)
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(0, [21.0], [5.0, 6.0])  # two disturbances for a model with one
    assert info.value.code == "stlc::mpc::length"
    # One row per disturbance, one column per horizon sample, is accepted.
    assert mpc.plan(0, [21.0], np.full((1, 5), 5.0)).status == "optimal"
