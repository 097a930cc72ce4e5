"""A user's own system from Python (issue 22): the least-violating trajectory of an infeasible
spec, a short horizon reported as a warning, and the horizon limit of `Spec.compile`."""

import warnings

import numpy as np
import pytest

import stlc

FIXTURES = "tests/fixtures/user"


def test_least_violation_finds_the_trajectory_that_misses_least(root):
    spec = stlc.Spec.load(root / FIXTURES / "dwell.stl")
    model = stlc.LinearModel.load(root / FIXTURES / "hold.toml")
    # `y >= 3` from y = 0 with y frozen: infeasible as a hard constraint ...
    with pytest.raises(stlc.MpcError) as info:
        stlc.solve(spec, model, [0.0])
    assert info.value.code == "stlc::solve::infeasible"
    # ... and missed by exactly 3 at best.
    solution = stlc.solve(spec, model, [0.0], objective="least_violation")
    assert solution.status == "optimal"
    assert solution.rho == pytest.approx(-3.0, abs=1e-6)
    assert not solution.verified
    assert solution.verdicts["r"] == (False, pytest.approx(-3.0, abs=1e-6))


def test_a_short_horizon_is_a_warning(root):
    spec = stlc.Spec.load(root / FIXTURES / "double_integrator.stl")
    model = stlc.LinearModel.load(root / FIXTURES / "double_integrator.toml")
    with pytest.warns(UserWarning, match="stlc::mpc::short_horizon: requirement `go_left` looks 8"):
        short = stlc.Mpc(spec, model, horizon=5)
    assert len(short.warnings) == 1 and "go_left" in short.warnings[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        covering = stlc.Mpc(spec, model, horizon=8)
    assert covering.warnings == []
    # The covering controller moves the integrator left (the declared range allows it).
    decision = covering.plan(0, np.array([5.0, 0.0]))
    assert decision.inputs[0] < 0


def test_a_run_with_an_end_warns_of_requirements_judged_at_the_start(root):
    # With `end`, a requirement that does not mention `end` is judged once, at sample 0: the
    # two-zone spec's `shared_source = q1 + q2 <= source_kw` would bind the first sample alone.
    spec = stlc.Spec.load(root / "specs" / "two_zones.stl")
    model = stlc.LinearModel.load(root / "models" / "two_zones.toml")
    with pytest.warns(UserWarning, match="stlc::mpc::judged_at_start: requirement `shared_source`"):
        ended = stlc.Mpc(spec, model, horizon=12, end=86400.0)
    assert [w.split("`")[1] for w in ended.warnings] == [
        "shared_source", "warm_up", "not_too_warm", "priority"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert stlc.Mpc(spec, model, horizon=12).warnings == []


def test_compile_refuses_a_horizon_beyond_the_limit(root):
    spec = stlc.Spec.load(root / FIXTURES / "dwell.stl")
    with pytest.raises(stlc.StlcError) as info:
        spec.compile(horizon=10**6)
    assert info.value.code == "stlc::compile::too_long"


def test_an_open_ended_eventually_is_kept_not_postponed(root):
    """Each `plan` also requires the instances of earlier samples whose window is still open,
    so the obligation of sample 0 (px <= -10 by sample 6) binds at every step until it is met;
    before, each step moved it one sample later and px never got there (docs/model.md)."""
    spec = stlc.Spec.load(root / FIXTURES / "reach_left.stl")
    model = stlc.LinearModel.load(root / "models" / "double_integrator.toml")
    mpc = stlc.Mpc(spec, model, horizon=10)
    x = np.zeros(4)
    px = [x[0]]
    for k in range(8):
        decision = mpc.plan(k, x)
        assert decision.status == "optimal", decision.status
        x = model.step(x, decision.inputs)
        px.append(x[0])
    assert min(px[:7]) <= -10.0, px


def test_a_trace_shorter_than_a_requirement_warns_that_its_verdict_is_truncated(root):
    """`go_left` looks 8 samples ahead: on 3 samples its windows are cut at the end, and the
    verdict, which the semantics still give (here "satisfied"), comes with the warning
    `stlc monitor` prints; on 9 samples there is none."""
    spec = stlc.Spec.load(root / FIXTURES / "double_integrator.stl")
    px = np.array([5.0, 2.0, -2.3, -3.0, -3.0, -3.0, -3.0, -3.0, -3.0])
    trace = {"px": px, "vx": np.zeros(len(px)), "ax": np.zeros(len(px))}
    short = {k: v[:3] for k, v in trace.items()}
    with pytest.warns(UserWarning, match="stlc::monitor::short_trace: requirement `go_left` "
                                         "looks 8 samples ahead but the trace has only 3"):
        verdict = spec.monitor(short)["go_left"]
    assert verdict.satisfied
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        full = spec.monitor(trace)["go_left"]
    assert full.satisfied
