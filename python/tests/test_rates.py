"""Rate terms and rate limits on inputs from Python (`cost={"rates": ...}`, do-mpc's
`rterm`, and `Mpc(rate_limits=...)`): the plan is the exact optimum of the stated quadratic
cost (the least-squares solution of the same linear MPC, computed here with numpy, as do-mpc
would solve it), and a rate limit bounds every move."""

import numpy as np
import pytest

import stlc

# A requirement that constrains nothing the cost would do: the plan is the cost's optimum.
SPEC = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
spec cap = q <= 5 kW;
"""
A, B, Q, R, REF, NP = 0.9, 0.5, 1.0, 0.1, 21.0, 6


def model():
    return stlc.LinearModel([[A]], [[B]], period=60.0, states=[("t", "degC")],
                            inputs=[("q", "kW")])


def least_squares(x0, s, previous):
    """argmin sum_i Q (t_{i+1} - REF)^2 + R q_i^2 + s (q_i - q_{i-1})^2 over q_0..q_{NP-1},
    with q_{-1} = previous (no first move term when None)."""
    rows, rhs = [], []
    for i in range(NP):  # t_{i+1} = A^{i+1} x0 + sum_j A^{i-j} B q_j
        row = np.zeros(NP)
        for j in range(i + 1):
            row[j] = A ** (i - j) * B
        rows.append(np.sqrt(Q) * row)
        rhs.append(np.sqrt(Q) * (REF - A ** (i + 1) * x0))
    for i in range(NP):
        row = np.zeros(NP)
        row[i] = np.sqrt(R)
        rows.append(row)
        rhs.append(0.0)
    for i in range(NP):
        row = np.zeros(NP)
        row[i] = np.sqrt(s)
        if i > 0:
            row[i - 1] = -np.sqrt(s)
        elif previous is None:
            continue
        rows.append(row)
        rhs.append(np.sqrt(s) * previous if i == 0 else 0.0)
    return np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]


@pytest.mark.parametrize("s", [0.0, 2.0, 20.0])
def test_the_plan_is_the_least_squares_optimum_of_the_cost_with_rate_terms(s):
    cost = {"outputs": {"t": (Q, REF)}, "inputs": {"q": R}, "rates": {"q": s},
            "tolerance": 1e-10}
    mpc = stlc.Mpc(stlc.Spec.parse(SPEC), model(), horizon=NP, cost=cost)
    first = mpc.plan(0, [20.5])
    expected = least_squares(20.5, s, None)
    assert np.all((expected > 0) & (expected < 5))  # interior: no bound is active
    np.testing.assert_allclose(first.planned_inputs[0], expected, atol=1e-6)
    applied = float(first.inputs[0])
    x1 = A * 20.5 + B * applied
    second = mpc.plan(1, [x1])
    np.testing.assert_allclose(second.planned_inputs[0], least_squares(x1, s, applied),
                               atol=1e-6)


def test_a_rate_weight_smooths_the_applied_input():
    def run(s):
        mpc = stlc.Mpc(stlc.Spec.parse(SPEC), model(), horizon=NP,
                       cost={"outputs": {"t": (Q, REF)}, "inputs": {"q": R}, "rates": {"q": s}})
        t, qs = 20.0, []
        for k in range(12):
            kick = 1.0 if k == 6 else 0.0  # the plant loses 1 degC at sample 6
            q = float(mpc.plan(k, [t]).inputs[0])
            qs.append(q)
            t = A * t + B * q - kick
        return np.array(qs)
    plain, smooth = run(0.0), run(20.0)
    tv = lambda u: float(np.abs(np.diff(u)).sum())  # noqa: E731
    assert tv(smooth) < 0.8 * tv(plain), (tv(plain), tv(smooth))


def test_a_rate_limit_bounds_every_move():
    mpc = stlc.Mpc(stlc.Spec.parse(SPEC), model(), horizon=NP, rate_limits={"q": 0.5},
                   cost={"outputs": {"t": (Q, REF)}, "inputs": {"q": R}})
    t, qs = 14.0, []
    for k in range(10):
        d = mpc.plan(k, [t])
        moves = np.diff(np.concatenate([[qs[-1]] if qs else [], d.planned_inputs[0]]))
        assert np.all(np.abs(moves) <= 0.5 + 1e-6), (k, moves)
        qs.append(float(d.inputs[0]))
        t = A * t + B * qs[-1]
    assert max(np.abs(np.diff(qs))) > 0.49  # the limit binds


def test_rate_settings_are_checked():
    spec = stlc.Spec.parse(SPEC)
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, model(), rate_limits={"Q": 1.0})
    assert info.value.code == "stlc::mpc::unknown_input" and "did you mean `q`" in str(info.value)
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, model(), rate_limits={"q": -1.0})
    assert info.value.code == "stlc::mpc::setting"
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, model(), cost={"rates": {"q": (1.0, 2.0)}})
    assert info.value.code == "stlc::mpc::cost" and "rate cost is one weight" in str(info.value)
    with pytest.raises(stlc.MpcError) as info:
        stlc.Mpc(spec, model(), cost={"rates": {"t": 1.0}})
    assert info.value.code == "stlc::mpc::cost_signal"


def test_a_reference_schedule_is_tracked_sample_by_sample():
    """do-mpc's `tvp` for a setpoint: `cost={"references": {"t": [...]}}` replaces the
    constant reference at every predicted sample (sample k + i + 1 of a plan at k compares
    with the schedule's entry k + i + 1, the last entry held beyond it)."""
    schedule = [21.0, 21.0, 20.5, 20.0, 20.0, 19.5]
    cost = {"outputs": {"t": (Q, REF)}, "inputs": {"q": R}, "references": {"t": schedule},
            "tolerance": 1e-10}
    mpc = stlc.Mpc(stlc.Spec.parse(SPEC), model(), horizon=NP, cost=cost)
    first = mpc.plan(0, [20.5])
    refs = [schedule[min(i + 1, len(schedule) - 1)] for i in range(NP)]
    rows, rhs = [], []
    for i in range(NP):
        row = np.zeros(NP)
        for j in range(i + 1):
            row[j] = A ** (i - j) * B
        rows.append(np.sqrt(Q) * row)
        rhs.append(np.sqrt(Q) * (refs[i] - A ** (i + 1) * 20.5))
    for i in range(NP):
        row = np.zeros(NP)
        row[i] = np.sqrt(R)
        rows.append(row)
        rhs.append(0.0)
    expected = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    assert np.all((expected > 0) & (expected < 5))
    np.testing.assert_allclose(first.planned_inputs[0], expected, atol=1e-6)
    constant = stlc.Mpc(stlc.Spec.parse(SPEC), model(), horizon=NP,
                        cost={"outputs": {"t": (Q, REF)}, "inputs": {"q": R}}).plan(0, [20.5])
    assert abs(first.planned_inputs[0][-1] - constant.planned_inputs[0][-1]) > 0.1

    with pytest.raises(stlc.MpcError) as bad:
        stlc.Mpc(stlc.Spec.parse(SPEC), model(), horizon=NP,
                 cost={"outputs": {"t": (Q, REF)}, "references": {"t": "warm"}})
    assert bad.value.code == "stlc::mpc::cost"
