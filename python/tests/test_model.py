"""LinearModel from numpy arrays and from files, EDMD fits from numpy data against
`stlc fit --data`, and a small closed loop with a LinearModel (the crate's doc example)."""

import random
import subprocess

import numpy as np
import pytest

import stlc



def test_arrays_give_the_model_of_the_file(root):
    """models/two_zones.toml is continuous time; the same arrays with `continuous=True` are
    sampled by the same zero-order hold."""
    loaded = stlc.LinearModel.load(root / "models" / "two_zones.toml")
    a = [[-0.00010833333333333334, 4.166666666666667e-05],
         [2.777777777777778e-05, -8.333333333333334e-05]]
    b = [[0.0008333333333333334, 0.0], [0.0, 0.0005555555555555556]]
    e = [[6.666666666666667e-05], [5.555555555555556e-05]]
    built = stlc.LinearModel(a, b, E=e, period=600.0, continuous=True,
                             states=[("t1", "degC"), ("t2", "degC")],
                             inputs=[("q1", "kW"), ("q2", "kW")],
                             disturbances=[("t_out", "degC")])
    assert built.states == loaded.states == ["t1", "t2"]
    assert built.inputs == loaded.inputs
    assert built.disturbances == loaded.disturbances == ["t_out"]
    np.testing.assert_allclose(built.A, loaded.A, rtol=1e-12)
    np.testing.assert_allclose(built.B, loaded.B, rtol=1e-12)
    np.testing.assert_allclose(built.E, loaded.E, rtol=1e-12)
    x, u, w = np.array([20.0, 18.0]), np.array([1.0, 0.5]), np.array([5.0])
    np.testing.assert_allclose(built.step(x, u, w), loaded.step(x, u, w), rtol=1e-12)
    # A discrete model is taken as given; the outputs default to the states.
    d = stlc.LinearModel([[0.5]], [[2.0]], period=1.0)
    assert d.outputs == d.states == ["x1"] and d.inputs == ["u1"]
    assert list(d.step([2.0], [1.0])) == [3.0]


def test_fit_from_numpy_equals_stlc_fit_data(root, stlc_bin, tmp_path):
    """The same transitions fitted in Python and by `stlc fit --data`: the same predictor.
    (EDMD fits any data; a cheap nonlinear map stands in for the plant's step.)"""
    rng = random.Random(3)
    n = 300
    x0 = np.array([[rng.uniform(15.0, 50.0) for _ in range(6)] for _ in range(n)])
    u = np.array([rng.choice([0.0, rng.uniform(21.2, 26.5)]) for _ in range(n)])
    w = np.full(n, 10.0)
    mix = np.array([[0.8 if i == j else 0.2 / 5 for j in range(6)] for i in range(6)])
    x1 = x0 @ mix.T + 0.3 * u[:, None] + 1e-3 * x0**2 - 0.05 * w[:, None]
    data = tmp_path / "transitions.csv"
    with open(data, "w") as f:
        names = [f"x{i}" for i in range(1, 7)]
        f.write(",".join([f"{s}_0" for s in names] + ["u"] + [f"{s}_1" for s in names] + ["w"]))
        f.write("\n")
        for i in range(n):
            f.write(",".join(repr(float(v)) for v in [*x0[i], u[i], *x1[i], w[i]]) + "\n")
    out = tmp_path / "p.json"
    subprocess.run([stlc_bin, "fit", "--data", str(data), "--no-validate", "--out", str(out)],
                   check=True, capture_output=True)
    cli = stlc.Predictor.load(out)
    ours = stlc.fit(x0, u, w, x1)
    assert ours.states == cli.states == [f"x{i}" for i in range(1, 7)]
    np.testing.assert_allclose(ours.model.A, cli.model.A, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.model.B, cli.model.B, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.model.C, cli.model.C, rtol=1e-9, atol=1e-12)
    z = ours.lift(x0[0])
    assert z.shape == (16,)
    np.testing.assert_allclose(z, cli.lift(x0[0]))
    # Saved and loaded again, the predictor is unchanged.
    again = tmp_path / "again.json"
    ours.save(again)
    np.testing.assert_array_equal(stlc.Predictor.load(again).model.A, ours.model.A)


def test_fit_rejects_mismatched_data():
    with pytest.raises(stlc.StlcError) as info:
        stlc.fit(np.zeros((5, 6)), np.zeros(5), np.zeros(5), np.zeros((4, 6)))
    assert info.value.code.startswith("stlc::")


def _recorded_runs(runs, length, seed):
    """Runs of a forced Van der Pol map (one Euler step of 0.05 s a sample) as transitions:
    within a run each `x1` is the next row's `x0`."""
    rng = np.random.default_rng(seed)
    x0, u, x1, episode = [], [], [], []
    for run in range(runs):
        x = rng.uniform(-2.0, 2.0, 2)
        for _ in range(length):
            force = rng.uniform(-1.0, 1.0)
            after = x + 0.05 * np.array([x[1], (1.0 - x[0] ** 2) * x[1] - x[0] + force])
            x0.append(x), u.append(force), x1.append(after), episode.append(run)
            x = after
    return np.array(x0), np.array(u), np.array(x1), np.array(episode)


def test_fit_of_recorded_runs_is_the_fit_of_their_transitions(root):
    """Numbered runs are lifted once a sample (a successor is the next row's lifted state);
    the predictor is bit for bit the one of the same rows as independent transitions."""
    plant = str(root / "plants" / "van-der-pol.toml")
    x0, u, x1, episode = _recorded_runs(20, 100, seed=5)
    # The plant's one disturbance is not recorded (and declared constant).
    w = None
    runs = stlc.fit(x0, u, w, x1, plant=plant, observables="degree:3", period=0.05,
                    episode=episode)
    independent = stlc.fit(x0, u, w, x1, plant=plant, observables="degree:3", period=0.05)
    np.testing.assert_array_equal(runs.model.A, independent.model.A)
    np.testing.assert_array_equal(runs.model.B, independent.model.B)
    assert runs.states == ["x1", "x2"]
    assert runs.model.E.shape == (9, 0)
    # The episode numbers are checked: one a row, whole, from 0, never decreasing.
    for bad, code in [(episode[:-1], "stlc::koopman::data_shape"),
                      (episode - 1, "stlc::koopman::episode"),
                      (episode - 1.0, "stlc::koopman::episode"),
                      (episode + 0.5, "stlc::koopman::episode"),
                      (episode[::-1], "stlc::koopman::episode_order")]:
        with pytest.raises(stlc.StlcError) as info:
            stlc.fit(x0, u, w, x1, plant=plant, observables="degree:3", period=0.05,
                     episode=bad)
        assert info.value.code == code, info.value


def test_fit_reads_arrays_of_any_layout_as_their_values(root):
    """C-contiguous float64 arrays are read where they are; Fortran order, strided views and
    other dtypes are copied in row order. All give the same predictor, bit for bit, and the
    caller's arrays are left as they were."""
    plant = str(root / "plants" / "van-der-pol.toml")
    x0, u, x1, episode = _recorded_runs(10, 50, seed=7)
    kept = x0.copy(), u.copy(), x1.copy()

    def fit(a, b, c):
        return stlc.fit(a, b, None, c, plant=plant, observables="degree:3", period=0.05,
                        episode=episode)

    reference = fit(x0, u, x1)
    loaded = stlc.fit(x0, u, None, x1, plant=stlc.Plant.load(plant), observables="degree:3",
                      period=0.05, episode=episode)
    np.testing.assert_array_equal(loaded.model.A, reference.model.A)
    padded = np.zeros((2 * x0.shape[0], 2))
    padded[::2] = x0
    layouts = {
        "Fortran order": (np.asfortranarray(x0), u, np.asfortranarray(x1)),
        "every other row of a larger array": (padded[::2], u, x1),
        "a column of a matrix": (x0, np.stack([u, u], axis=1)[:, 1], x1),
        "lists": (x0.tolist(), u.tolist(), x1.tolist()),
    }
    for label, arrays in layouts.items():
        got = fit(*arrays)
        np.testing.assert_array_equal(got.model.A, reference.model.A, err_msg=label)
        np.testing.assert_array_equal(got.model.B, reference.model.B, err_msg=label)
    for before, now in zip(kept, (x0, u, x1)):
        np.testing.assert_array_equal(before, now)


ROOM = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 10 min] (t >= 20 degC);
"""


def test_room_closed_loop_with_a_linear_model():
    """The crate's doc example (src/lib.rs) in Python: t+ = 0.9 t + 0.5 q + 0.1 t_out."""
    spec = stlc.Spec.parse(ROOM)
    model = stlc.LinearModel([[0.9]], [[0.5]], E=[[0.1]], period=60.0,
                             states=[("t", "degC")], inputs=[("q", "kW")],
                             disturbances=[("t_out", "degC")])
    mpc = stlc.Mpc(spec, model, horizon=10,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    assert mpc.end_sample is None and mpc.input_names == ["q"]
    t = 21.0
    trace = []
    for k in range(12):
        d = mpc.plan(k, [t], [5.0])
        assert d.status == "optimal" and d.feasible
        q = float(d.inputs[0])
        assert 0.0 <= q <= 5.0
        assert d.predicted["t"][0] == pytest.approx(t)
        assert d.planned_inputs.shape == (1, 10)
        trace.append((t, q))
        t = 0.9 * t + 0.5 * q + 0.1 * 5.0
    ts = np.array([s[0] for s in trace])
    assert np.all(ts >= 20.0 - 1e-6)
    # The applied run satisfies the spec, as the monitor sees it.
    assert spec.monitor({"t": ts, "q": [s[1] for s in trace]})["comfort"].satisfied
