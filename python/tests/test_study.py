"""Studies (issue 28): the core objects pickle to equal objects; `stlc.study.closed_loops`
runs the warm-water closed loop as `stlc mpc` does, with scenario overrides; the same study on
a Dask LocalCluster (2 worker processes) and on a process pool gives the same DataFrame row for
row, and a restart of the cluster mid-study loses and duplicates no scenario; results
round-trip through Parquet and CSV with their hashes; falsification finds the worst
scenario it reports."""

import concurrent.futures
import json
import multiprocessing
import os
import pickle
import signal
import subprocess

import numpy as np
import pandas as pd
import pytest

import stlc
from stlc import study

W = 10.0  # degC, the paper's outside temperature


@pytest.fixture(scope="module")
def paper(root, stlc_bin, tmp_path_factory):
    """Spec, predictor (`stlc fit`, the paper's default), plant and settings of `stlc mpc`,
    and that command's summary for x0 = 15 degC."""
    work = tmp_path_factory.mktemp("study")
    predictor = work / "predictor.json"
    subprocess.run([stlc_bin, "fit", "--no-validate", "--out", str(predictor)],
                   check=True, capture_output=True)
    out = work / "run"
    subprocess.run([stlc_bin, "mpc", str(root / "specs" / "warm_water.stl"), "--predictor",
                    str(predictor), "--out", str(out), "--no-plots"],
                   check=False, capture_output=True)
    summary = json.loads((out / "summary.json").read_text())
    spec = stlc.Spec.load(root / "specs" / "warm_water.stl")
    return (spec, stlc.Predictor.load(predictor), stlc.Plant.load(root / "plants" /
            "reconstructed.toml"), study.Settings.paper(), summary)


def grid():
    """A small Table 2 style grid: x0 by t_start, with one forecast error."""
    out = []
    for x0 in (10.0, 20.0, 30.0):
        for t_start in (300.0, 420.0):
            out.append({"x0": x0, "params": {"t_start": t_start}, "disturbance": W})
    out.append({"x0": 15.0, "disturbance": W, "forecast_error": 3.0})
    out.append({"x0": 25.0, "disturbance": np.linspace(5.0, 15.0, 31)})
    return out


def behaviour(df):
    return df.drop(columns=list(study.TIMING_COLUMNS))


@pytest.fixture(scope="module")
def reference(paper):
    spec, model, plant, settings, _ = paper
    return study.closed_loops(spec, model, plant, grid(), settings)


def test_core_objects_pickle_to_equal_objects(root, paper):
    spec, model, plant, settings, _ = paper
    overridden = stlc.Spec.load(root / "specs" / "warm_water.stl", params={"t_start": 300})
    linear = stlc.LinearModel([[0.9, 0.1], [0.0, 0.8]], [[0.5], [0.2]], [[1.0, 0.0]],
                              E=[[0.1], [0.0]], f=[0.01, 0.0], period=60.0,
                              states=[("t", "degC"), "s"], inputs=[("q", "kW")],
                              outputs=[("y", "degC")], disturbances=[("t_out", "degC")])
    preset = stlc.Plant.load("calibrated")
    for obj in (spec, overridden, model, linear, plant, preset, settings):
        back = pickle.loads(pickle.dumps(obj))
        assert back is not obj and type(back) is type(obj)
        assert back == obj, type(obj)
    assert overridden != spec and pickle.loads(pickle.dumps(overridden)).params == {"t_start": 300.0}
    assert pickle.loads(pickle.dumps(linear)) != pickle.loads(pickle.dumps(model.model))
    # Equal objects behave alike: the same lift, the same verdict.
    x = np.full(6, 15.0)
    assert np.array_equal(pickle.loads(pickle.dumps(model)).lift(x), model.lift(x))
    trace = {"y": np.full(21, 41.0), "u": np.full(21, 22.0), "w": np.full(21, W)}
    assert (pickle.loads(pickle.dumps(overridden)).monitor(trace)["phi1"].robustness
            == overridden.monitor(trace)["phi1"].robustness)
    assert plant.disturbances == ["w"] and len(plant.states) == 6
    assert settings.digest() == study.Settings.paper().digest()
    assert settings != study.Settings(**{**settings.to_dict(), "horizon": 12})


def test_one_scenario_is_the_closed_loop_of_stlc_mpc(paper):
    spec, model, plant, settings, summary = paper
    df = study.closed_loops(spec, model, plant, [{"x0": 15.0, "disturbance": W}], settings)
    row = df.iloc[0]
    assert row["termination"] == "horizon_reached"
    verdicts = {v["name"]: v for v in summary["plant_verdicts"]}
    for name in ("phi1", "phi2"):
        assert row[f"{name}.satisfied"] == verdicts[name]["satisfied"]
        assert row[f"{name}.robustness"] == pytest.approx(verdicts[name]["robustness"],
                                                          abs=1e-9)
    assert row["energy"] == pytest.approx(summary["energy"], rel=1e-9)
    # The paper's loop softens steps 4, 5 and 6 (docs/experiments.md).
    assert row["softened_steps"] == len(summary["infeasible_steps"]) == 3
    assert row["fallback_steps"] == 0 and row["plan_s_max"] > 0
    assert row["robustness"] == min(row["phi1.robustness"], row["phi2.robustness"])


def test_scenario_overrides_change_the_loop(paper, reference):
    spec, model, plant, settings, _ = paper
    df = reference
    assert list(df["scenario"]) == list(range(len(grid())))
    # `params` is the same as a spec checked with that override.
    own = study.closed_loops(stlc.Spec.load(spec.name, params={"t_start": 300.0}), model, plant,
                             [{"x0": 10.0, "disturbance": W}], settings)
    assert behaviour(own).drop(columns=["scenario"]).iloc[0].to_dict() == \
        behaviour(df).drop(columns=["scenario", "param.t_start"]).iloc[0].to_dict()
    assert df["param.t_start"].iloc[0] == 300.0 and np.isnan(df["param.t_start"].iloc[6])
    # From 10 degC, 300 s is out of reach and 420 s is not (Table 2); from 30 degC both are.
    assert not df["phi1.satisfied"].iloc[0] and df["phi1.satisfied"].iloc[1]
    assert df["phi1.satisfied"].iloc[4] and df["phi1.satisfied"].iloc[5]
    # A forecast 3 degC too warm is a different loop from the exact one.
    exact = study.closed_loops(spec, model, plant, [{"x0": 15.0, "disturbance": W}], settings)
    assert df["energy"].iloc[6] != exact["energy"].iloc[0]
    # So is a disturbance series that is not constant.
    assert np.isfinite(df["energy"].iloc[7])


def test_bad_scenarios_raise_typed_errors(paper):
    spec, model, plant, settings, _ = paper
    with pytest.raises(stlc.StudyError) as e:
        study.closed_loops(spec, model, plant, [{"x0": [1.0, 2.0], "disturbance": W}], settings)
    assert e.value.code == "stlc::study::scenario"
    with pytest.raises(stlc.StudyError) as e:
        study.closed_loops(spec, model, plant, [{"x0": 15.0}], settings)
    assert e.value.code == "stlc::study::no_disturbance"
    open_ended = study.Settings(**{k: v for k, v in settings.to_dict().items() if k != "end"})
    with pytest.raises(stlc.StudyError) as e:
        study.closed_loops(spec, model, plant, [{"x0": 15.0, "disturbance": W}], open_ended)
    assert e.value.code == "stlc::study::open_ended"
    for bad, code in (({"x0": "warm", "disturbance": W}, "stlc::study::scenario"),
                      ({"x0": float("nan"), "disturbance": W}, "stlc::study::non_finite"),
                      ({"x0": 15.0, "disturbance": [W, None]}, "stlc::study::non_finite"),
                      ({"x0": 15.0, "disturbance": [[W]]}, "stlc::study::scenario"),
                      ({"x0": 15.0, "disturbance": W, "forecast_eror": 1.0},
                       "stlc::study::scenario")):
        with pytest.raises(stlc.StudyError) as e:
            study.closed_loops(spec, model, plant, [bad], settings)
        assert e.value.code == code, bad
    with pytest.raises(stlc.StudyError):
        study.Settings(horizn=10)
    with pytest.raises(stlc.PlantError):
        stlc.Plant.load("no-such-preset")
    # A scenario the library rejects (x0 outside the plant's declared ranges) is an error row
    # with on_error="record", and the others still run.
    scenarios = [{"x0": 15.0, "disturbance": W}, {"x0": 1e6, "disturbance": W}]
    with pytest.raises(stlc.StudyError) as e:
        study.closed_loops(spec, model, plant, scenarios, settings)
    assert e.value.code and e.value.code.startswith("stlc::")
    df = study.closed_loops(spec, model, plant, scenarios, settings, on_error="record")
    assert df["error"].isna().tolist() == [True, False]
    assert df["error"].iloc[1] == e.value.code


def test_results_round_trip_with_their_hashes(paper, reference, tmp_path):
    spec, model, plant, settings, _ = paper
    meta = reference.attrs["stlc"]
    assert meta["spec_sha256"] == study.metadata(spec, model, plant, settings)["spec_sha256"]
    assert meta["model_sha256"] != study.metadata(spec, model.model, plant, settings)["model_sha256"]
    for write, read, name in ((study.write_parquet, study.read_parquet, "r.parquet"),
                              (study.write_csv, study.read_csv, "r.csv")):
        write(reference, tmp_path / name)
        back = read(tmp_path / name)
        for key in ("spec_sha256", "model_sha256", "plant_sha256", "settings_sha256"):
            assert back.attrs["stlc"][key] == meta[key]
        assert json.loads(back.attrs["stlc"]["settings"]) == settings.to_dict()
        pd.testing.assert_frame_equal(behaviour(back), behaviour(reference),
                                      check_dtype=False)


@pytest.fixture(scope="module")
def linearized(stlc_bin, tmp_path_factory):
    """The L-MPC model of `stlc sweep --compare-linear`: `stlc fit --linearize`."""
    path = tmp_path_factory.mktemp("linear") / "linear.json"
    subprocess.run([stlc_bin, "fit", "--linearize", "--no-validate", "--out", str(path)],
                   check=True, capture_output=True)
    return stlc.Predictor.load(path)


def model_scenarios():
    return [{"x0": 15.0, "disturbance": W}, {"x0": 15.0, "disturbance": W, "model": "linear"},
            {"x0": 30.0, "params": {"t_start": 300.0}, "disturbance": W, "model": "linear"},
            {"x0": 30.0, "params": {"t_start": 300.0}, "disturbance": W}]


def test_a_scenario_names_the_model_of_its_controller(paper, linearized):
    """Model error as a scenario: `model` picks one of `models` for the controller against the
    same plant; its row is the row of a study run with that model."""
    spec, model, plant, settings, _ = paper
    df = study.closed_loops(spec, model, plant, model_scenarios(), settings,
                            models={"linear": linearized})
    assert df["model"].isna().tolist() == [True, False, False, True]
    assert (df["model"].iloc[1:3] == "linear").all()
    columns = ["termination", "phi1.satisfied", "phi1.robustness", "phi2.satisfied",
               "phi2.robustness", "energy", "softened_steps", "fallback_steps",
               "infeasible_steps"]
    for i, m in ((0, model), (1, linearized), (2, linearized), (3, model)):
        s = {k: v for k, v in model_scenarios()[i].items() if k != "model"}
        own = study.closed_loops(spec, m, plant, [s], settings)
        assert own[columns].iloc[0].to_dict() == df[columns].iloc[i].to_dict(), i
    # From 15 degC the K-MPC plant satisfies phi1 and the L-MPC one misses it by millikelvin
    # (docs/experiments.md, Table 2).
    assert df["phi1.satisfied"].tolist()[:2] == [True, False]
    assert -0.01 < df["phi1.robustness"].iloc[1] < 0
    # A perturbed model is a LinearModel of edited matrices: the linearized model's own
    # matrices give its row, a heat pump 5 % stronger than the plant's (B x 1.05) another.
    m = linearized.model
    named = lambda names: [(n, {"u": "kW"}.get(n, "degC")) for n in names]  # noqa: E731

    def matrices(B):
        return stlc.LinearModel(m.A, B, m.C, D=m.D, E=m.E, f=m.f, g=m.g, period=m.period,
                                states=named(m.states), inputs=named(m.inputs),
                                outputs=named(m.outputs), disturbances=named(m.disturbances))

    edited = study.closed_loops(
        spec, model, plant,
        [{"x0": 15.0, "disturbance": W, "model": k} for k in ("same", "strong")], settings,
        models={"same": matrices(m.B), "strong": matrices(1.05 * m.B)})
    assert edited[columns].iloc[0].to_dict() == df[columns].iloc[1].to_dict()
    assert edited["phi1.robustness"].iloc[1] < df["phi1.robustness"].iloc[1] - 0.1
    meta = df.attrs["stlc"]
    assert json.loads(meta["models_sha256"]) == {
        "linear": study.metadata(spec, linearized, plant, settings)["model_sha256"]}
    assert meta["model_sha256"] == study.metadata(spec, model, plant, settings)["model_sha256"]
    with pytest.raises(stlc.StudyError) as e:
        study.closed_loops(spec, model, plant, model_scenarios(), settings)
    assert e.value.code == "stlc::study::unknown_model"
    with pytest.raises(stlc.StudyError) as e:
        study.closed_loops(spec, model, plant, model_scenarios(), settings,
                           models={"linear": "linear.json"})
    assert e.value.code == "stlc::study::model"


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                       host="127.0.0.1", dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_gives_the_in_process_frame_row_for_row(paper, reference, client):
    spec, model, plant, settings, _ = paper
    df = study.closed_loops(spec, model, plant, grid(), settings, client, batch_seconds=0.001)
    assert df.attrs["stlc"]["batches"] >= 2  # several tasks, not one
    pd.testing.assert_frame_equal(behaviour(df), behaviour(reference))


def test_named_models_travel_to_the_workers(paper, linearized, client):
    spec, model, plant, settings, _ = paper
    ref = study.closed_loops(spec, model, plant, model_scenarios() * 2, settings,
                             models={"linear": linearized})
    df = study.closed_loops(spec, model, plant, model_scenarios() * 2, settings, client,
                            batch_seconds=0.01, models={"linear": linearized})
    pd.testing.assert_frame_equal(behaviour(df), behaviour(ref))


def test_a_restart_mid_study_loses_and_duplicates_no_scenario(paper, reference, client):
    spec, model, plant, settings, _ = paper
    restarts = []

    def restart_once(done, total):
        if not restarts:
            assert done < total  # batches still pending when the workers go
            client.restart()
            restarts.append(done)

    df = study.closed_loops(spec, model, plant, grid(), settings, client, batch_seconds=0.001,
                            progress=restart_once)
    assert restarts and df.attrs["stlc"]["resubmitted"] >= 1
    assert df["scenario"].is_unique and list(df["scenario"]) == list(range(len(grid())))
    pd.testing.assert_frame_equal(behaviour(df), behaviour(reference))


def test_a_killed_worker_process_loses_and_duplicates_no_scenario(paper, reference, client):
    spec, model, plant, settings, _ = paper
    client.wait_for_workers(2, timeout=60)
    before = client.run(os.getpid)
    victim = sorted(before)[0]
    killed = []

    def kill_once(done, total):
        if not killed:
            assert done < total
            # The worker processes are this machine's: the nanny restarts the one killed.
            os.kill(before[victim], signal.SIGKILL)
            killed.append(before[victim])

    df = study.closed_loops(spec, model, plant, grid(), settings, client, batch_seconds=0.001,
                            progress=kill_once)
    assert killed
    assert df["scenario"].is_unique and list(df["scenario"]) == list(range(len(grid())))
    pd.testing.assert_frame_equal(behaviour(df), behaviour(reference))
    assert _dead(killed[0])  # the process did die


def _dead(pid):
    """Whether process `pid` has exited (gone, or a zombie its nanny has not reaped yet)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        with open(f"/proc/{pid}/status") as f:
            return any(line.startswith("State:") and "Z" in line for line in f)
    except FileNotFoundError:
        return True


def test_a_process_pool_gives_the_same_frame(paper, reference):
    spec, model, plant, settings, _ = paper
    with concurrent.futures.ProcessPoolExecutor(
            2, mp_context=multiprocessing.get_context("spawn")) as pool:
        df = study.closed_loops(spec, model, plant, grid(), settings, pool, batch_seconds=0.05)
    pd.testing.assert_frame_equal(behaviour(df), behaviour(reference))


def test_falsification_finds_the_worst_scenario_it_reports(paper):
    spec, model, plant, settings, _ = paper

    def scenario(p):
        return {"x0": p["x0"], "disturbance": p["w"]}

    space = {"x0": (10.0, 30.0), "w": (0.0, 20.0)}
    r = study.falsify(spec, model, plant, settings, space, scenario, requirement="phi1",
                      samples=6, generations=2, population=4, seed=1)
    ev = r.evaluations
    assert len(ev) == 6 + 2 * 4 and set(ev["stage"]) == {"random", "cma"}
    assert r.closed_loops == len(ev) + 1
    assert r.robustness == pytest.approx(ev["robustness"].min(), abs=1e-12)
    assert ev["x0"].between(10.0, 30.0).all() and ev["w"].between(0.0, 20.0).all()
    # The trace is the worst scenario's closed loop: the monitor on it gives its robustness.
    trace = r.trace
    assert trace["w"].eq(r.point["w"]).all() and trace["x1"].iloc[0] == r.point["x0"]
    verdict = spec.monitor({"y": trace["y"].to_numpy(), "u": trace["u"].to_numpy(),
                            "w": trace["w"].to_numpy()})["phi1"]
    assert verdict.robustness == pytest.approx(r.robustness, abs=1e-9)
    assert r.falsified == (r.robustness < 0)
    data = r.figure_data()
    assert len(data["best_so_far"]) == len(ev) and "y" in data["trace"]
    nm = study.falsify(spec, model, plant, settings, space, scenario, requirement="phi1",
                       samples=4, method="nelder-mead", generations=2, population=4, seed=1)
    assert set(nm.evaluations["stage"]) == {"random", "nelder-mead"}
    assert len(nm.evaluations) <= 4 + 8 + 1


def test_the_table2_study_is_the_sweep_of_stlc(root, stlc_bin, paper, tmp_path):
    """The paper's Table 2 as a study of 42 scenarios gives `stlc sweep`'s table: (c) the
    plant satisfies phi1 and phi2, and (b) no step was softened."""
    spec, model, plant, settings, _ = paper
    predictor = tmp_path / "predictor.json"
    model.save(predictor)
    subprocess.run([stlc_bin, "sweep", str(root / "specs" / "warm_water.stl"), "--predictor",
                    str(predictor), "--out", str(tmp_path / "sweep")], check=True,
                   capture_output=True)
    table = pd.read_csv(tmp_path / "sweep" / "table2.csv")
    scenarios = [{"x0": float(r.x0), "params": {"t_start": float(r.t_start)}, "disturbance": W}
                 for r in table.itertuples()]
    df = study.closed_loops(spec, model, plant, scenarios, settings)
    assert df["satisfied"].astype(int).tolist() == table["plant_satisfied"].tolist()
    assert (df["softened_steps"] == 0).astype(int).tolist() == table["loop_feasible"].tolist()
    assert 0 < table["plant_satisfied"].sum() < len(table)  # both verdicts occur
