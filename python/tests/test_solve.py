"""`stlc.solve` (trajectory synthesis, `stlc solve`): stlpy's ReachAvoid at a short horizon,
its trajectory confirmed by `spec.monitor`, and the errors with their `stlc::` codes."""

import numpy as np
import pytest

import stlc

X0 = [1.0, 2.0, 0.0, 0.0]  # stlpy's ReachAvoid start (px, py, vx, vy)


@pytest.fixture(scope="module")
def reach_avoid(root):
    return (stlc.Spec.load(root / "specs" / "stlpy" / "reach_avoid.stl", params={"T": 10}),
            stlc.LinearModel.load(root / "models" / "double_integrator.toml"))


def test_reach_avoid_maximises_robustness_and_the_monitor_confirms_it(reach_avoid):
    spec, model = reach_avoid
    solution = stlc.solve(spec, model, X0, horizon=10)
    assert solution.status == "optimal" and solution.verified
    # The goal box is 1 wide: its centre, reached within 10 steps, has robustness 0.5.
    assert solution.rho == pytest.approx(0.5, abs=1e-6)
    assert solution.objective == pytest.approx(solution.rho, abs=1e-9)
    trajectory = solution.trajectory
    assert sorted(trajectory) == ["ax", "ay", "px", "py", "vx", "vy"]
    assert all(v.shape == (11,) and v.dtype == np.float64 for v in trajectory.values())
    assert np.allclose(trajectory["px"][0:1], [1.0]) and np.allclose(trajectory["py"][0:1], [2.0])
    assert np.allclose(solution.time, np.arange(11.0))
    # The monitor, from Python, on the returned trajectory: the verdict `solve` reports.
    verdict = spec.monitor(trajectory, period=1.0)["reach_avoid"]
    assert verdict.satisfied
    assert verdict.robustness >= solution.rho - 1e-3
    assert solution.verdicts["reach_avoid"] == (True, pytest.approx(verdict.robustness))
    stats = solution.stats
    assert stats["binaries"] > 0 and stats["rows"] > 0 and stats["solves"] >= 1
    assert stats["build_s"] >= 0 and stats["solve_s"] >= 0


def test_default_horizon_is_the_spec_horizon(reach_avoid):
    spec, model = reach_avoid
    assert stlc.solve(spec, model, X0).trajectory["px"].shape == (11,)


def test_l1_cost_objective_meets_the_spec(reach_avoid):
    spec, model = reach_avoid
    solution = stlc.solve(spec, model, X0, horizon=10, objective="cost", cost="l1",
                          weights={"ax": 1.0, "ay": 1.0})
    assert solution.status == "optimal" and solution.verified
    verdict = spec.monitor(solution.trajectory)["reach_avoid"]
    assert verdict.satisfied
    # The cost is the sum of |u| over the inputs 0 .. T-1 (the last, held sample is no input).
    effort = sum(np.abs(solution.trajectory[u][:10]).sum() for u in ("ax", "ay"))
    assert solution.objective == pytest.approx(effort, abs=1e-6)


def test_infeasible_raises_with_its_code_unless_not_strict(root, reach_avoid):
    _, model = reach_avoid
    # Three steps at |a| <= 0.5 cannot carry (1, 2) into the goal box (7..8, 8..9).
    short = stlc.Spec.load(root / "specs" / "stlpy" / "reach_avoid.stl", params={"T": 3})
    with pytest.raises(stlc.MpcError) as info:
        stlc.solve(short, model, X0)
    assert info.value.code == "stlc::solve::infeasible"
    assert "no trajectory of 3 steps" in str(info.value)
    solution = stlc.solve(short, model, X0, strict=False)
    assert solution.status == "infeasible"
    assert solution.trajectory is None and not solution.verified and solution.verdicts == {}


def test_a_model_that_does_not_name_the_spec_signals_raises_binding(reach_avoid):
    spec, _ = reach_avoid
    eye = np.eye(4)
    renamed = stlc.LinearModel(eye, np.zeros((4, 2)), period=1.0,
                               states=["x", "y", "vx", "vy"], inputs=["ax", "ay"])
    with pytest.raises(stlc.MpcError) as info:
        stlc.solve(spec, renamed, X0, horizon=10)
    assert info.value.code == "stlc::mpc::binding"


def test_bad_arguments(reach_avoid):
    spec, model = reach_avoid
    with pytest.raises(ValueError, match="objective"):
        stlc.solve(spec, model, X0, objective="fastest")
    with pytest.raises(ValueError, match="cost"):
        stlc.solve(spec, model, X0, weights={"ax": 1.0})
    with pytest.raises(stlc.MpcError) as info:
        stlc.solve(spec, model, X0[:3], horizon=10)
    assert info.value.code is not None and info.value.code.startswith("stlc::mpc::")


def test_a_spec_without_horizon_needs_one(reach_avoid):
    _, model = reach_avoid
    now_only = stlc.Spec.parse("period 1 s;\ninput ax in [-1, 1];\ninput ay in [-1, 1];\n"
                               "state px;\nstate py;\n"
                               "state vx;\nstate vy;\nspec cap = ax <= 0.5;")
    with pytest.raises(stlc.MpcError) as info:
        stlc.solve(now_only, model, X0)
    assert info.value.code == "stlc::solve::no_horizon"
    assert stlc.solve(now_only, model, X0, horizon=2).verified


def test_repr(reach_avoid):
    spec, model = reach_avoid
    text = repr(stlc.solve(spec, model, X0, horizon=10))
    assert text.startswith('Solution(status="optimal", rho=0.5') and "verified=True" in text
