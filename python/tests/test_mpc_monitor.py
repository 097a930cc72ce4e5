"""The controller's hosted monitor from Python (`Mpc(monitor=True)`): the verdicts of
`Decision.verdicts` and `Mpc.finish_monitor()` are `spec.monitor`'s on the measured trace, at
every sample and for every requirement."""

import numpy as np
import pytest

import stlc

ROOM = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 5 min] (t >= 20 degC);
spec warm_soon = eventually[0 s, 3 min] (t >= 21.5 degC);
spec cap = q <= 4 kW;
spec recent = historically[0 s, 2 min] (q <= 4.5 kW);
"""


def room_model():
    return stlc.LinearModel([[0.9]], [[0.5]], E=[[0.1]], period=60.0,
                            states=[("t", "degC")], inputs=[("q", "kW")],
                            disturbances=[("t_out", "degC")])


def test_hosted_verdicts_equal_spec_monitor_of_the_measured_trace():
    spec = stlc.Spec.parse(ROOM, name="room.stl")
    mpc = stlc.Mpc(spec, room_model(), horizon=6, monitor=True,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    assert mpc.monitored_requirements == spec.requirements
    samples = 14
    t, trace, hosted = 19.0, {"t": [], "q": [], "t_out": []}, []
    for k in range(samples):
        t_out = 5.0 + k % 4  # varies, so that the verdicts are not all alike
        decision = mpc.plan(k, [t], [t_out])
        # A sample's verdicts come once its applied input is final, never ahead.
        assert all(d.sample < k for d in decision.verdicts)
        assert decision.predicted_robustness is not None
        hosted.extend(decision.verdicts)
        q = float(decision.inputs[0])
        trace["t"].append(t)
        trace["q"].append(q)
        trace["t_out"].append(t_out)
        t = 0.9 * t + 0.5 * q + 0.1 * t_out
    hosted.extend(mpc.finish_monitor())

    offline = spec.monitor({k: np.array(v) for k, v in trace.items()}, period=60.0)
    assert len(hosted) == len(offline) * samples
    for index, (name, verdict) in enumerate(offline.items()):
        mine = sorted((d for d in hosted if d.requirement == name), key=lambda d: d.sample)
        assert [d.sample for d in mine] == list(range(samples)), name
        assert all(d.index == index for d in mine)
        assert [d.satisfied for d in mine] == list(verdict.satisfied_per_sample), name
        assert [d.robustness for d in mine] == list(verdict.robustness_per_sample), name
    # Not all alike: the comparison covers both outcomes.
    assert {d.satisfied for d in hosted} == {True, False}
    # The verdicts whose windows the end of the run cut are marked, and only those: a
    # requirement's value at sample i reads samples up to i + its horizon.
    horizon = {"comfort": 5, "warm_soon": 3, "cap": 0, "recent": 0}
    assert sorted((d.requirement, d.sample) for d in hosted if d.truncated) == sorted(
        (name, k) for name, h in horizon.items() for k in range(samples) if k + h >= samples)
    assert "truncated=True" in repr(next(d for d in hosted if d.truncated))


def test_without_monitor_no_verdicts():
    spec = stlc.Spec.parse(ROOM)
    mpc = stlc.Mpc(spec, room_model(), horizon=6,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    assert mpc.monitored_requirements == []
    for k in range(3):
        assert mpc.plan(k, [19.0 + k], [5.0]).verdicts == []
    assert mpc.finish_monitor() == []


def test_a_relaxation_budget_of_zero_applies_a_fallback_at_every_step():
    spec = stlc.Spec.parse(ROOM, name="room.stl")
    cost = {"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}}
    mpc = stlc.Mpc(spec, room_model(), horizon=6, cost=cost, relaxation_budget=0,
                   safe_input=[3.0])
    first = mpc.plan(0, [21.0], [5.0])
    # No relaxation may run: no incumbent, no previous plan, so the given safe input.
    assert first.status == "safe_input"
    assert first.inputs == pytest.approx([3.0])
    second = mpc.plan(1, [21.0], [5.0])
    assert second.status in ("shifted_plan", "safe_input")
    unlimited = stlc.Mpc(spec, room_model(), horizon=6, cost=cost, warm_start=True)
    assert unlimited.plan(0, [21.0], [5.0]).status == "optimal"


def test_deadline_and_relaxation_budget_are_exclusive_and_safe_input_is_checked():
    spec = stlc.Spec.parse(ROOM, name="room.stl")
    with pytest.raises(ValueError, match="not both"):
        stlc.Mpc(spec, room_model(), deadline=0.05, relaxation_budget=3)
    with pytest.raises(stlc.MpcError) as e:
        stlc.Mpc(spec, room_model(), relaxation_budget=1, safe_input=[9.0])
    assert "safe_input" in str(e.value)
