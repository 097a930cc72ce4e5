"""The controller's ways out and in (issue 26): after an infeasible step under
`policy="stop"`, `set_applied` says what the plant got and the run goes on with its history;
`finish_run` takes the last measurement of a run with `end`, which `plan` refuses, so that
the hosted monitor judges the sample `spec.monitor` does; and the messages for a wrong `cost`
or wrong-sized name lists say what is wrong where it is."""

import numpy as np
import pytest

import stlc

ROOM = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 5 min] (t >= 20 degC);
spec cap = q <= 4 kW;
"""

ROOM_END = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, end] (t >= 20 degC);
spec low = historically[0 s, 1 min] (q <= 4 kW);
"""

COST = {"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}}


def room_model():
    return stlc.LinearModel([[0.9]], [[0.5]], E=[[0.1]], period=60.0,
                            states=[("t", "degC")], inputs=[("q", "kW")],
                            disturbances=[("t_out", "degC")])


def test_after_an_infeasible_step_set_applied_keeps_the_history():
    spec = stlc.Spec.parse(ROOM)
    mpc = stlc.Mpc(spec, room_model(), horizon=6, policy="stop", monitor=True, cost=COST)
    # 10 degC cannot reach 20 degC in one step (q <= 5 kW): no plan.
    first = mpc.plan(0, [10.0], [5.0])
    assert first.status == "infeasible" and first.inputs is None
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(1, [14.0], [5.0])
    assert info.value.code == "stlc::mpc::no_applied_input"
    # Named as a Python caller spells it too, not as a Rust path (`Mpc::set_applied`).
    assert "`set_applied`" in str(info.value) and "::set_applied" not in str(info.value)
    mpc.set_applied([5.0])  # what the plant's fallback did
    second = mpc.plan(1, [14.0], [5.0])
    assert second.sample == 1
    # The hosted monitor judged sample 0 with the applied 5 kW: `cap` (q <= 4) fails by 1.
    cap = [d for d in second.verdicts if d.requirement == "cap"]
    assert [(d.sample, d.robustness) for d in cap] == [(0, -1.0)]
    assert mpc.next_sample == 2


def run_to_end(mpc, last_t):
    t, trace, hosted, planned = 21.0, {"t": [], "q": [], "t_out": []}, [], None
    for k in range(mpc.end_sample):
        d = mpc.plan(k, [t], [5.0])
        hosted.extend(d.verdicts)
        q = float(d.inputs[0])
        planned = float(d.planned_inputs[0][1])
        for name, v in [("t", t), ("q", q), ("t_out", 5.0)]:
            trace[name].append(v)
        t = 0.9 * t + 0.5 * q + 0.1 * 5.0
    return trace, hosted, planned


def test_finish_run_shows_the_hosted_monitor_the_last_sample():
    spec = stlc.Spec.parse(ROOM_END)
    mpc = stlc.Mpc(spec, room_model(), horizon=4, end=360.0, monitor=True, cost=COST)
    assert mpc.end_sample == 6
    trace, hosted, planned = run_to_end(mpc, 19.0)
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(6, [19.0], [5.0])
    assert info.value.code == "stlc::mpc::past_end"
    assert "finish_run" in str(info.value) and "::finish_run" not in str(info.value)
    # The plant fell to 19 degC at the last sample: `comfort` is violated there only.
    hosted.extend(mpc.finish_run(6, [19.0], [5.0]))
    for name, v in [("t", 19.0), ("q", planned), ("t_out", 5.0)]:
        trace[name].append(v)
    offline = spec.monitor({k: np.array(v) for k, v in trace.items()}, period=60.0)
    assert not offline["comfort"].satisfied
    for name, verdict in offline.items():
        mine = sorted((d for d in hosted if d.requirement == name), key=lambda d: d.sample)
        assert [d.robustness for d in mine] == list(verdict.robustness_per_sample), name
        assert [d.satisfied for d in mine] == list(verdict.satisfied_per_sample), name
    assert mpc.next_sample == 0


def test_without_finish_run_the_hosted_verdict_misses_the_last_sample():
    """What `finish_run` fixes: `finish_monitor` alone closes the trace one sample short."""
    spec = stlc.Spec.parse(ROOM_END)
    mpc = stlc.Mpc(spec, room_model(), horizon=4, end=360.0, monitor=True, cost=COST)
    _, hosted, _ = run_to_end(mpc, 19.0)
    hosted.extend(mpc.finish_monitor())
    comfort = [d for d in hosted if d.requirement == "comfort"]
    assert len(comfort) == 6 and comfort[0].satisfied


def test_a_cost_typo_says_what_shape_is_expected():
    spec = stlc.Spec.parse(ROOM)
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, room_model(), cost={"outputs": {"t": 16.0}})
    assert info.value.code == "stlc::mpc::cost"
    message = str(info.value)
    assert 'cost["outputs"]["t"]' in message and "(weight, reference)" in message
    assert "PyTuple" not in message
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, room_model(), cost={"output": {"t": (1.0, 21.0)}})
    assert "did you mean `outputs`" in str(info.value)
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, room_model(), cost={"inputs": {"q": (0.1, 0.0)}})
    assert "one weight" in str(info.value)


def test_wrong_sized_name_lists_are_blamed_not_the_matrices():
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.eye(2), np.ones((2, 1)), period=1.0, states=["a", "b", "c"])
    # The code stays the one this case always had; the message blames the names now.
    assert info.value.code == "stlc::model::shape"
    message = str(info.value)
    assert "`states` names 3 states, but there are 2 (rows of `A`)" in message
    assert "`a` in" not in message
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.eye(2), np.ones((2, 1)), period=1.0, inputs=["u", "v"])
    assert "`inputs` names 2 inputs, but there are 1 (columns of `B`)" in str(info.value)
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.eye(2), np.ones((2, 1)), C=np.ones((1, 2)), period=1.0,
                         outputs=["y", "z"])
    assert "(rows of `C`)" in str(info.value)
    with pytest.raises(stlc.ModelError) as info:
        stlc.LinearModel(np.eye(2), np.ones((2, 1)), E=np.ones((2, 1)), period=1.0,
                         disturbances=["w", "v"])
    assert "(columns of `E`)" in str(info.value)


def test_step_and_fit_refuse_nan_instead_of_returning_or_misreporting_it():
    m = stlc.LinearModel(np.eye(2), np.ones((2, 1)), period=1.0)
    with pytest.raises(stlc.ModelError) as info:
        m.step([np.nan, 1.0], [1.0])
    assert info.value.code == "stlc::model::non_finite" and "`x[0]`" in str(info.value)
    rng = np.random.default_rng(1)
    x0, x1 = rng.uniform(15, 50, (40, 6)), rng.uniform(15, 50, (40, 6))
    u, w = rng.uniform(0, 26, 40), np.full(40, 10.0)
    x0[7, 2] = np.nan
    with pytest.raises(stlc.FitError) as info:
        stlc.fit(x0, u, w, x1)
    assert info.value.code == "stlc::koopman::non_finite"
    assert "row 7, column 2" in str(info.value)
    with pytest.raises(stlc.FitError) as info:
        stlc.fit(x1, u[:-1], w, x1)
    assert info.value.code == "stlc::koopman::data_shape" and "`u` has 39 rows" in str(info.value)
    x0[7, 2] = 20.0
    with pytest.raises(stlc.FitError) as info:
        stlc.fit(x0, np.zeros(40), w, x1)
    assert info.value.code == "stlc::koopman::zero_row" and "the row `u`" in str(info.value)
    with pytest.raises(stlc.FitError) as info:
        stlc.fit(x0 * 1e120, u, w, x1 * 1e120)
    assert info.value.code == "stlc::koopman::row_overflow"


def test_compile_refuses_what_the_cli_refuses():
    spec = stlc.Spec.parse(ROOM)
    for horizon in [10**6, 10**7, 10**30, -1]:
        with pytest.raises(stlc.CompileError) as info:
            spec.compile(horizon=horizon)
        assert info.value.code == "stlc::compile::too_long", horizon
    with pytest.raises(stlc.CompileError) as info:
        spec.compile(horizon=5, end=10**6)
    assert info.value.code == "stlc::compile::too_long"
    with pytest.raises(stlc.CompileError) as info:
        spec.compile(horizon=2.5)
    assert info.value.code == "stlc::python::not_an_integer"


def test_an_input_limit_on_a_name_that_is_no_input_is_refused():
    """It was taken in silently: the limit then bounded nothing."""
    spec = stlc.Spec.parse(ROOM)
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, room_model(), input_limits={"Q": (0.0, 3.0)})
    assert info.value.code == "stlc::mpc::unknown_input"
    assert "`Q`" in str(info.value) and "did you mean `q`" in str(info.value)
    assert stlc.Mpc(spec, room_model(), input_limits={"q": (0.0, 3.0)}).input_names == ["q"]


def test_numpy_integers_are_counts():
    """`k` from `numpy.arange` is an integer to Python (`operator.index`), and so here."""
    spec = stlc.Spec.parse(ROOM)
    assert spec.compile(np.int64(5)).to_lp()
    mpc = stlc.Mpc(spec, room_model(), horizon=np.int32(6), cost=COST)
    for k in np.arange(3):
        assert mpc.plan(k, [21.0], [5.0]).sample == k
    with pytest.raises(stlc.MpcError) as info:
        mpc.plan(np.float64(3.0), [21.0], [5.0])
    assert info.value.code == "stlc::python::not_an_integer"
