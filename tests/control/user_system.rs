//! A user's own system through `stlc mpc --model`: none of the warm-water defaults leak in,
//! and nothing is reported satisfied that the run could not know (issue 22).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::stlc_in_process as stlc;
use std::path::PathBuf;

use stlc::cli::{CliError, Exit};

const SPEC: &str = "tests/fixtures/user/double_integrator.stl";
const MODEL: &str = "tests/fixtures/user/double_integrator.toml";
const PLANT: &str = "tests/fixtures/user/double_integrator_plant.toml";
const FORECAST: &str = "tests/fixtures/user/calm.csv";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn out_dir(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("stlc-user-system-{}-{name}", std::process::id()));
    dir.display().to_string()
}

/// `stlc mpc` of the double integrator from px = 5 over `duration`, extra flags appended.
fn run_double_integrator(
    name: &str,
    duration: &str,
    extra: &[&str],
) -> (Result<Exit, CliError>, String, String) {
    let dir = out_dir(name);
    let mut args = vec![
        "mpc",
        SPEC,
        "--model",
        MODEL,
        "--plant",
        PLANT,
        "--forecast",
        FORECAST,
        "--x0",
        "5,0",
        "--duration",
        duration,
        "--no-plots",
        "--out",
        &dir,
    ];
    args.extend_from_slice(extra);
    let (r, out) = stlc(&args);
    (r, out, dir)
}

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let j = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(j).unwrap().parse().unwrap())
        .collect()
}

/// Without cost flags and with `ax in [-50, 50]` declared, the controller applies negative
/// accelerations (the paper's [0, 26.5] kW used to clamp every input) and the plant meets the
/// spec. Failed on main before: `ax` never went below 0 and `go_left` was violated.
#[test]
fn a_user_model_gets_its_declared_input_range_and_no_paper_cost() {
    let (r, out, dir) = run_double_integrator("negative", "20 s", &[]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(
        out.contains("go_left          satisfied at all 13 samples judged"),
        "{out}"
    );
    let csv = std::fs::read_to_string(PathBuf::from(&dir).join("signals.csv")).unwrap();
    let ax = column(&csv, "ax");
    assert!(ax.iter().any(|&a| a < -1.0), "{ax:?}");
    assert!(ax.iter().all(|&a| (-50.0..=50.0).contains(&a)), "{ax:?}");
    // A unitless input has no energy.
    assert!(!out.contains("energy"), "{out}");
}

/// The controller core warns, at the requirement, when the horizon is shorter than what the
/// requirement looks ahead (8 samples here), and not when it covers it.
#[test]
fn a_short_horizon_is_a_warning_at_the_requirement() {
    let source = std::fs::read_to_string(root().join(SPEC)).unwrap();
    let spec = stlc::check_file(root().join(SPEC), &stlc::CheckOptions::default()).unwrap();
    let model = stlc::LinearModel::load(root().join(MODEL)).unwrap();
    let mpc = |horizon| {
        stlc::Mpc::new(
            &spec,
            model.clone(),
            stlc::MpcSettings {
                horizon,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let short = mpc(5);
    let [stlc::mpc::MpcWarning::ShortHorizon(w)] = short.warnings() else {
        panic!("one warning expected: {:?}", short.warnings());
    };
    assert_eq!(w.requirement, "go_left");
    assert_eq!((w.needed, w.horizon), (8, 5));
    let at = &source[w.at.start as usize..w.at.end as usize];
    assert!(at.starts_with("spec go_left"), "{at}");
    assert!(mpc(8).warnings().is_empty());
}

/// A run with an end time judges every requirement once, at sample 0: the controller warns,
/// at each requirement that does not mention `end`, that it binds its first window alone
/// (the two-zone spec's `shared_source = q1 + q2 <= source_kw` binds sample 0 only), and
/// says nothing of the paper's spec, whose requirements both read to `end`; open-ended, the
/// two-zone spec has no such warning.
#[test]
fn a_run_with_an_end_warns_of_requirements_it_judges_at_the_start() {
    let check =
        |path: &str| stlc::check_file(root().join(path), &stlc::CheckOptions::default()).unwrap();
    let zones = check("specs/two_zones.stl");
    let model = stlc::LinearModel::load(root().join("models/two_zones.toml")).unwrap();
    let mpc = |end_s| {
        stlc::Mpc::new(
            &zones,
            model.clone(),
            stlc::MpcSettings {
                horizon: 12,
                end_s,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let ended = mpc(Some(86_400.0));
    let judged: Vec<(&str, u64)> = ended
        .warnings()
        .iter()
        .filter_map(|w| match w {
            stlc::mpc::MpcWarning::JudgedAtStart(j) => Some((j.requirement.as_str(), j.reads)),
            stlc::mpc::MpcWarning::ShortHorizon(_) => None,
        })
        .collect();
    assert_eq!(
        judged,
        [
            ("shared_source", 0),
            ("warm_up", 12),
            ("not_too_warm", 0),
            ("priority", 0)
        ]
    );
    let w = &ended.warnings()[0];
    assert_eq!(
        miette::Diagnostic::code(w)
            .map(|c| c.to_string())
            .as_deref(),
        Some("stlc::mpc::judged_at_start")
    );
    assert!(
        w.to_string().contains("constrains samples 0 to 0 only"),
        "{w}"
    );
    assert!(mpc(None).warnings().is_empty());
    let paper = check("specs/warm_water.stl");
    assert!(stlc::mpc::judged_at_start(&paper, Some(1200.0)).is_empty());
}

/// An open-ended `eventually` is kept, not postponed: each step also requires the instances of
/// the earlier samples whose window is still open, so the obligation of sample 0 still binds
/// at sample 5 (docs/model.md). Failed before: every plan was `optimal`, each moving the goal
/// one sample later, and the plant violated `reach` at all 25 judged samples.
#[test]
fn an_open_ended_eventually_is_not_postponed() {
    let dir = out_dir("reach-left");
    let (r, out) = stlc(&[
        "mpc",
        "tests/fixtures/user/reach_left.stl",
        "--model",
        "models/double_integrator.toml",
        "--x0",
        "0,0,0,0",
        "--duration",
        "30 s",
        "--horizon",
        "10",
        "--no-plots",
        "--out",
        &dir,
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(
        out.contains("reach            satisfied at all 25 samples judged"),
        "{out}"
    );
    let csv = std::fs::read_to_string(PathBuf::from(&dir).join("signals.csv")).unwrap();
    let px = column(&csv, "x:px");
    // Sample 0's window ends at sample 6.
    assert!(px.iter().take(7).any(|&p| p <= -10.0), "{px:?}");
}

/// A pending instance the measured past already violated is lost, not required: only step 0
/// (whose own instance reads the measured px = -1) is softened, not the three steps after it
/// while that instance's window is still open. The report counts the one violated sample.
#[test]
fn a_lost_instance_does_not_soften_the_steps_after_it() {
    let (r, out) = stlc(&[
        "mpc",
        "tests/fixtures/user/stay_right.stl",
        "--model",
        MODEL,
        "--x0",
        "-1,0",
        "--duration",
        "12 s",
        "--no-plots",
        "--out",
        &out_dir("stay-right"),
    ]);
    assert_eq!(r.unwrap(), Exit::Failure, "{out}");
    assert!(
        out.contains("stay             VIOLATED at 1 of 10 samples judged"),
        "{out}"
    );
    assert!(out.contains("(first violation at sample 0)"), "{out}");
    assert!(out.contains("softened steps: 1 (samples 0 to 0)"), "{out}");
}

/// A duration that is not a whole number of periods is refused (it ran one period short).
#[test]
fn a_partial_last_period_is_refused() {
    let (r, _, _) = run_double_integrator("partial", "20.5 s", &[]);
    let e = r.unwrap_err();
    assert_eq!(e.exit_code, 2);
    assert_eq!(
        e.report.code().unwrap().to_string(),
        "stlc::simulate::duration_not_whole"
    );
    assert!(format!("{:?}", e.report).contains("`--duration 20 s`"));
}

/// A run shorter than the requirement's window judges it at no sample: "not judged" and a
/// failing exit, never "satisfied at all 0 samples".
#[test]
fn a_requirement_judged_at_no_sample_is_not_judged() {
    let (r, out, _) = run_double_integrator("short", "7 s", &[]);
    assert_eq!(r.unwrap(), Exit::Failure, "{out}");
    assert!(
        out.contains(
            "go_left          not judged: its window (8 samples) is longer than the run (7 samples)"
        ),
        "{out}"
    );
    assert!(!out.contains("satisfied"), "{out}");
}

/// `signals.csv` is a trace `stlc monitor` reads for the spec that produced it: role-prefixed
/// columns resolve, and the final sample holds the last input instead of NaN.
#[test]
fn the_signals_file_is_a_monitor_trace() {
    let (r, out, dir) = run_double_integrator("monitor", "20 s", &[]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    let path = PathBuf::from(&dir).join("signals.csv");
    let csv = std::fs::read_to_string(&path).unwrap();
    assert!(!csv.contains("NaN"), "{csv}");
    let (r, out) = stlc(&["monitor", SPEC, "--trace", &path.display().to_string()]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(out.contains("go_left  yes"), "{out}");
}

/// `stlc simulate`'s trace is a trace `stlc monitor` reads for a spec over the plant's
/// signals: the heater warmed from 10 degC at full power reaches 18 degC after about 161 s
/// (`T = 20 - 10 exp(-0.01 t)`) and stays there, below the cap; at no power it never warms.
#[test]
fn the_simulated_trace_is_a_monitor_trace() {
    let dir = PathBuf::from(out_dir("simulate-monitor"));
    std::fs::create_dir_all(&dir).unwrap();
    let monitor = |power: &str| {
        let trace = dir
            .join(format!("heater-{power}.csv"))
            .display()
            .to_string();
        let u = format!("q={power}");
        let (r, out) = stlc(&[
            "simulate",
            "--plant",
            "tests/fixtures/user/heater.toml",
            "--x0",
            "10",
            "--u",
            &u,
            "--w",
            "Ta=10",
            "--period",
            "60 s",
            "--duration",
            "900 s",
            "--out",
            &trace,
        ]);
        assert_eq!(r.unwrap(), Exit::Success, "{out}");
        let header = std::fs::read_to_string(&trace).unwrap();
        assert!(!header.contains("NaN"), "{header}");
        stlc(&[
            "monitor",
            "tests/fixtures/user/heater.stl",
            "--trace",
            &trace,
        ])
    };
    let (r, out) = monitor("1");
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(out.contains("warm  yes"), "{out}");
    assert!(out.contains("cap   yes"), "{out}");
    let (r, out) = monitor("0");
    assert_eq!(r.unwrap(), Exit::Failure, "{out}");
    assert!(out.contains("warm  no"), "{out}");
}

/// A linear model alone runs: without `--plant` it is its own plant (stepped exactly), and
/// without disturbances it needs no forecast.
#[test]
fn a_model_alone_is_its_own_plant() {
    let dir = out_dir("alone");
    let (r, out) = stlc(&[
        "mpc",
        SPEC,
        "--model",
        MODEL,
        "--x0",
        "5,0",
        "--duration",
        "20 s",
        "--no-plots",
        "--out",
        &dir,
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(
        out.contains("on the model itself (simulated exactly)"),
        "{out}"
    );
    assert!(out.contains("go_left          satisfied"), "{out}");
}

/// A user's model has no default initial state (the paper's 15 degC is not the user's).
#[test]
fn a_model_run_needs_an_initial_state() {
    let dir = out_dir("no-x0");
    let (r, _) = stlc(&[
        "mpc",
        SPEC,
        "--model",
        MODEL,
        "--duration",
        "20 s",
        "--no-plots",
        "--out",
        &dir,
    ]);
    let e = r.unwrap_err();
    assert_eq!(e.exit_code, 2);
    assert_eq!(
        e.report.code().unwrap().to_string(),
        "stlc::mpc::no_initial_state"
    );
}

/// A spec that mentions `end` runs with a user's model to the end of `--duration`, and is
/// judged over the whole run.
#[test]
fn a_spec_with_end_runs_to_the_duration() {
    let dir = out_dir("end");
    let (r, out) = stlc(&[
        "mpc",
        "tests/fixtures/user/double_integrator_end.stl",
        "--model",
        MODEL,
        "--x0",
        "5,0",
        "--duration",
        "15 s",
        "--horizon",
        "15",
        "--no-plots",
        "--out",
        &dir,
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(
        out.starts_with("run to the spec's end: 15 samples of 1 s"),
        "{out}"
    );
    assert!(
        out.contains("settle           satisfied over the whole run"),
        "{out}"
    );
}

/// The two cascaded tanks (an expression plant with square roots, two inputs) under K-MPC
/// from a Koopman predictor fitted by `stlc fit`: with the default horizon of 10 samples (the
/// band requirement looks 18 samples ahead, `stlc::mpc::short_horizon`, tested in
/// `a_short_horizon_is_a_warning_at_the_requirement`) and with 18, it holds at every sample
/// on the plant: each step carries the earlier instances of `reach_band` still open,
/// so their deadlines come within the short horizon before they pass. (Before issue 22 every
/// step was `optimal` and the plant violated it at every sample; before the pending
/// instances, the short horizon still violated it.)
#[test]
fn two_tanks_hold_their_band_with_a_short_horizon_too() {
    let predictor = out_dir("two-tanks-predictor.json");
    let (r, out) = stlc(&[
        "fit",
        "--plant",
        "plants/two-tanks.toml",
        "--period",
        "5 s",
        "--dictionary",
        "degree:2+tps:20",
        "--excitation",
        "steps",
        "--episodes",
        "100",
        "--episode-length",
        "60",
        "--out",
        &predictor,
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    let run = |horizon: &str| {
        let dir = out_dir(&format!("two-tanks-{horizon}"));
        stlc(&[
            "mpc",
            "specs/two_tanks.stl",
            "--plant",
            "plants/two-tanks.toml",
            "--predictor",
            &predictor,
            "--forecast",
            "data/two_tanks_inflow.csv",
            "--duration",
            "10 min",
            "--horizon",
            horizon,
            "--x0",
            "10,8",
            "--no-plots",
            "--out",
            &dir,
        ])
    };
    let (r, out) = run("10");
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(
        out.contains("reach_band       satisfied at all 103 samples judged"),
        "{out}"
    );
    let (r, out) = run("18");
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    assert!(
        out.contains("reach_band       satisfied at all 103 samples judged"),
        "{out}"
    );
    assert!(out.contains("no_overflow      satisfied"), "{out}");
}

/// A binary file given as a config, plant, predictor or model is bad content (exit 1, "not
/// UTF-8 text" with the byte offset), not an I/O error (exit 2).
#[test]
fn binary_files_are_bad_content_with_the_offset() {
    let garbage = out_dir("garbage.toml");
    std::fs::write(&garbage, b"name = \"x\"\n\xff\xfe\x00binary").unwrap();
    for flags in [
        vec!["mpc", "specs/warm_water.stl", "--config", &garbage],
        vec!["mpc", "specs/warm_water.stl", "--plant", &garbage],
        vec!["mpc", "specs/warm_water.stl", "--predictor", &garbage],
        vec!["solve", SPEC, "--model", &garbage, "--x0", "0,0"],
    ] {
        let (r, _) = stlc(&flags);
        let e = r.unwrap_err();
        let text: Vec<String> = e.report.chain().map(ToString::to_string).collect();
        let text = text.join(": ");
        assert_eq!(e.exit_code, 1, "{flags:?}: {text}");
        assert!(
            text.contains("is not UTF-8 text: invalid byte at offset 11 (line 2, column 1)"),
            "{flags:?}: {text}"
        );
    }
}

/// The error of a CLI run: its exit code, its stable code and its message chain.
fn failure(args: &[&str]) -> (u8, String, String) {
    let (r, _) = stlc(args);
    let e = r.expect_err("the run should fail");
    let code = e.report.code().map(|c| c.to_string()).unwrap_or_default();
    let text: Vec<String> = e.report.chain().map(ToString::to_string).collect();
    let help = e.report.help().map(|h| h.to_string()).unwrap_or_default();
    (e.exit_code, code, format!("{} | {help}", text.join(": ")))
}

/// Hostile model, plant and config files of issue 22: each is refused at load with a stable
/// code, exit 1, and a message that names the key and the value (no solver status later).
#[test]
fn hostile_files_are_refused_at_load() {
    let write = |name: &str, text: String| {
        let path = out_dir(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let model = std::fs::read_to_string(MODEL).unwrap();
    let furlong = write(
        "furlong-model.toml",
        model.replacen(
            "{ name = \"px\", unit = \"\" }",
            "{ name = \"px\", unit = \"furlong\" }",
            1,
        ),
    );
    assert_ne!(std::fs::read_to_string(&furlong).unwrap(), model);
    let (exit, code, text) = failure(&["solve", SPEC, "--model", &furlong, "--x0", "0,0"]);
    assert_eq!(
        (exit, code.as_str()),
        (1, "stlc::model::unknown_unit"),
        "{text}"
    );
    assert!(
        text.contains("`states[0]`") && text.contains("`furlong`"),
        "{text}"
    );

    let huge = write(
        "huge-model.toml",
        model.replacen("a = [[0.0, 1.0]", "a = [[1e308, 1.0]", 1),
    );
    let (exit, code, text) = failure(&["solve", SPEC, "--model", &huge, "--x0", "0,0"]);
    assert_eq!(
        (exit, code.as_str()),
        (1, "stlc::model::entry_too_large"),
        "{text}"
    );
    assert!(
        text.contains("`a[0][0]`") && text.contains("1e308"),
        "{text}"
    );

    let plant = std::fs::read_to_string("plants/two-zones.toml").unwrap();
    let degc = write(
        "degc-plant.toml",
        plant.replacen("unit = \"degC\"", "unit = \"degc\"", 1),
    );
    let (exit, code, text) = failure(&["simulate", "--plant", &degc, "--x0", "20,20"]);
    assert_eq!(
        (exit, code.as_str()),
        (1, "stlc::plant::unknown_unit"),
        "{text}"
    );
    assert!(text.contains("did you mean `degC`?"), "{text}");

    for (line, key) in [
        ("[mpc]\nq = 1e300\n", "mpc.q"),
        ("[mpc]\nr = -1\n", "mpc.r"),
        ("[mpc]\nreference = 1e300\n", "mpc.reference"),
        ("[plant]\nw = 1e300\n", "plant.w"),
    ] {
        let config = write("hostile-config.toml", line.to_owned());
        let (exit, code, text) = failure(&["mpc", "specs/warm_water.stl", "--config", &config]);
        assert_eq!(
            (exit, code.as_str()),
            (1, "stlc::experiment::config_value"),
            "{line}: {text}"
        );
        assert!(text.contains(key), "{line}: {text}");
    }
}

/// A plant file may leave out `[[disturbance]]`: the plant is fitted and simulated with no
/// outside signal (it used to need a dummy one).
#[test]
fn a_plant_without_disturbance_fits() {
    let plant = out_dir("calm-plant.toml");
    std::fs::write(
        &plant,
        "name = \"calm\"\nschema = \"stlc.plant\"\nversion = 1\nform = \"lti\"\n[time]\nunit = \"s\"\n\
         [[state]]\nname = \"y\"\nunit = \"degC\"\n[[input]]\nname = \"u\"\nunit = \"kW\"\nrange = [0, 1]\n\
         [[output]]\nname = \"y\"\nunit = \"degC\"\n[matrices]\nA = [[-0.01]]\nB = [[0.1]]\nC = [[1.0]]\n",
    )
    .unwrap();
    let predictor = out_dir("calm-predictor.json");
    let (r, out) = stlc(&[
        "fit",
        "--plant",
        &plant,
        "--dictionary",
        "degree:2",
        "--period",
        "10 s",
        "--out",
        &predictor,
    ]);
    assert!(r.is_ok(), "{out}");
    let fitted = stlc::koopman::Predictor::load(std::path::Path::new(&predictor)).unwrap();
    assert!(fitted.model().signals().disturbances.is_empty());
}

/// `stlc mpc --plant` a plant file that is not the paper's, without a predictor: the
/// in-process fit is `stlc fit`'s default for such a plant (its declared ranges, degree 2),
/// not the paper's dictionary and input range (which drove `q` to 24.9 kW, outside the
/// plant's [0, 1]).
#[test]
fn a_user_plant_is_fitted_on_its_own_ranges() {
    let dir = out_dir("heater");
    let (r, out) = stlc(&[
        "mpc",
        "tests/fixtures/user/heater.stl",
        "--plant",
        "tests/fixtures/user/heater.toml",
        "--x0",
        "10",
        "--out",
        &dir,
    ]);
    assert!(r.is_ok(), "{out}");
    assert!(out.contains("monomials up to degree 2"), "{out}");
    assert!(out.contains("warm   satisfied"), "{out}");
    assert!(out.contains("cap    satisfied"), "{out}");
    let trace = std::fs::read_to_string(PathBuf::from(&dir).join("trace.csv")).unwrap();
    let q = column(&trace, "q");
    assert!(!q.is_empty());
    assert!(
        q.iter().all(|v| v.is_nan() || (0.0..=1.0).contains(v)),
        "{q:?}"
    );
}

/// An open-ended run writes `summary.json` with each requirement's verdict, and a model file
/// given as `--plant` is simulated as that model (one schema: a model file is a valid plant);
/// where a plant file is needed, a model file gets a message saying so.
#[test]
fn open_ended_runs_write_a_summary_and_a_model_is_a_plant() {
    let dir = out_dir("model-as-plant");
    let (r, out) = stlc(&[
        "mpc",
        SPEC,
        "--plant",
        MODEL,
        "--x0",
        "5,0",
        "--duration",
        "10 s",
        "--out",
        &dir,
    ]);
    assert!(r.is_ok(), "{out}");
    assert!(
        out.contains("on the model itself (simulated exactly)"),
        "{out}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(PathBuf::from(&dir).join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["passed"], true, "{summary}");
    assert_eq!(summary["samples"], 10, "{summary}");
    let requirement = &summary["requirements"][0];
    assert_eq!(requirement["name"], "go_left");
    assert_eq!(requirement["verdict"], "satisfied");
    assert!(requirement["robustness"].as_f64().unwrap() > 0.0);

    // A continuous-time model file is an LTI plant everywhere: the shipped two-zone model
    // simulates exactly as the two-zone plant file; a discrete-time one cannot be.
    let simulate = |plant: &str| {
        let (r, out) = stlc(&[
            "simulate",
            "--plant",
            plant,
            "--x0",
            "18,20",
            "--u",
            "q1=2,q2=1",
            "--w",
            "t_out=5",
            "--duration",
            "2 h",
            "--period",
            "600 s",
        ]);
        assert!(r.is_ok(), "{out}");
        out
    };
    assert_eq!(
        simulate("models/two_zones.toml"),
        simulate("plants/two-zones.toml")
    );
    let (exit, code, text) = failure(&["simulate", "--plant", "models/double_integrator.toml"]);
    assert_eq!(
        (exit, code.as_str()),
        (1, "stlc::plant::model_file"),
        "{text}"
    );
    assert!(text.contains("--model FILE --duration D"), "{text}");
}

/// A schedule value outside the plant's range names the schedule file and line; a plant
/// without disturbances simulates to a trace without an empty column, its state and output
/// of one name told apart as the monitor reads them.
#[test]
fn schedules_name_their_line_and_traces_their_columns() {
    let schedule = out_dir("hot-schedule.csv");
    std::fs::write(&schedule, "u,w\n5,10\n99,10\n5,10\n").unwrap();
    let (exit, code, text) = failure(&["simulate", "--inputs", &schedule]);
    assert_eq!(
        (exit, code.as_str()),
        (1, "stlc::simulate::schedule_range"),
        "{text}"
    );
    assert!(
        text.contains("line 3 of") && text.contains("`u` = 99 kW"),
        "{text}"
    );

    let plant = out_dir("still-plant.toml");
    std::fs::write(
        &plant,
        "name = \"still\"\nschema = \"stlc.plant\"\nversion = 1\nform = \"lti\"\n[time]\nunit = \"s\"\n\
         [[state]]\nname = \"y\"\nunit = \"degC\"\n[[input]]\nname = \"u\"\nunit = \"kW\"\nrange = [0, 1]\n\
         [[output]]\nname = \"y\"\nunit = \"degC\"\n[matrices]\nA = [[-0.01]]\nB = [[0.1]]\nC = [[1.0]]\n",
    )
    .unwrap();
    let (r, out) = stlc(&[
        "simulate",
        "--plant",
        &plant,
        "--x0",
        "20",
        "--u",
        "u=0.5",
        "--duration",
        "30 s",
        "--period",
        "10 s",
    ]);
    assert!(r.is_ok(), "{out}");
    let mut lines = out.lines();
    assert_eq!(lines.next(), Some("t,x:y,y:y,u"), "{out}");
    assert!(
        lines.all(|l| l.split(',').count() == 4 && !l.ends_with(',')),
        "{out}"
    );
}

/// One schema for a linear system: a model file may be written in the LTI plant file's
/// spelling (`[[state]]` tables, `[matrices]` with `A, B, E, C`) and reads as the same
/// model; both spellings at once are refused.
#[test]
fn a_model_file_reads_the_plant_files_spelling() {
    let plant_spelling = r#"
schema = "stlc.model"
version = 1
time = "continuous"
period_s = 600.0

[[state]]
name = "t1"
unit = "degC"
description = "zone 1"

[[state]]
name = "t2"
unit = "degC"

[[input]]
name = "q1"
unit = "kW"
range = [0, 4]

[[input]]
name = "q2"
unit = "kW"

[[disturbance]]
name = "t_out"
unit = "degC"

[matrices]
A = [[-0.00010833333333333334, 4.166666666666667e-05], [2.777777777777778e-05, -8.333333333333334e-05]]
B = [[0.0008333333333333334, 0.0], [0.0, 0.0005555555555555556]]
E = [[6.666666666666667e-05], [5.555555555555556e-05]]
"#;
    let path = out_dir("plant-spelling.toml");
    std::fs::write(&path, plant_spelling).unwrap();
    let read = stlc::model::LinearModel::load(std::path::Path::new(&path)).unwrap();
    let shipped =
        stlc::model::LinearModel::load(std::path::Path::new("models/two_zones.toml")).unwrap();
    assert_eq!(read.matrices(), shipped.matrices());
    assert_eq!(read.signals(), shipped.signals());

    let both = out_dir("both-spellings.toml");
    std::fs::write(
        &both,
        plant_spelling.replace(
            "period_s = 600.0",
            "period_s = 600.0\nb = [[1.0, 0.0], [0.0, 1.0]]",
        ),
    )
    .unwrap();
    let (exit, code, text) = failure(&["solve", SPEC, "--model", &both, "--x0", "0,0"]);
    assert_eq!(
        (exit, code.as_str()),
        (1, "stlc::model::two_spellings"),
        "{text}"
    );
}

/// The two-zone day of docs/case-two-zones.md from the command line, extra flags appended:
/// (`stlc` output, the signals trace).
fn two_zone_day(name: &str, extra: &[&str]) -> (String, String) {
    let dir = out_dir(name);
    let mut args = vec![
        "mpc",
        "specs/two_zones.stl",
        "--plant",
        "plants/two-zones.toml",
        "--model",
        "models/two_zones.toml",
        "--forecast",
        "data/outside_24h.csv",
        "--duration",
        "24 h",
        "--horizon",
        "12",
        "--x0",
        "16,17",
        "--track",
        "t1=21",
        "--track",
        "t2=21",
        "--effort",
        "q1=0.01",
        "--effort",
        "q2=0.01",
        "--no-plots",
        "--out",
        &dir,
    ];
    args.extend_from_slice(extra);
    let (r, out) = stlc(&args);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    let csv = std::fs::read_to_string(PathBuf::from(&dir).join("signals.csv")).unwrap();
    (out, csv)
}

/// The moves of an input over the applied samples (the last row applies none).
fn moves(csv: &str, input: &str) -> Vec<f64> {
    column(csv, input)
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .collect()
}

/// The rows of a signals trace without their last two fields (the plan and solve times,
/// which differ between runs of the same loop).
fn without_plan_times(csv: &str) -> Vec<String> {
    csv.lines()
        .map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            // `plan_ms` and `solve_ms`, the last two columns.
            fields.truncate(fields.len().saturating_sub(2));
            fields.join(",")
        })
        .collect()
}

/// do-mpc's `rterm` and rate limits from the command line and from the config file: a rate
/// penalty lowers the inputs' total variation, a rate limit bounds every move, and the spec
/// still holds on the plant.
#[test]
fn rate_penalties_and_limits_smooth_the_inputs_and_keep_the_spec() {
    let (plain_out, plain) = two_zone_day("rate-plain", &[]);
    let (rate_out, rated) = two_zone_day("rate-weight", &["--rate", "q1=0.5", "--rate", "q2=0.5"]);
    for out in [&plain_out, &rate_out] {
        for requirement in ["shared_source", "warm_up", "not_too_warm", "priority"] {
            assert!(
                out.lines()
                    .any(|l| l.contains(requirement) && l.contains("satisfied at all")),
                "{requirement}: {out}"
            );
        }
    }
    for input in ["q1", "q2"] {
        let (before, after): (f64, f64) = (
            moves(&plain, input).iter().sum(),
            moves(&rated, input).iter().sum(),
        );
        assert!(
            after < 0.9 * before,
            "{input}: total variation {before} -> {after}"
        );
    }

    // A limit of 0.2 kW a sample on q1, from the flag and from the config's `max_moves`.
    let config = std::env::temp_dir().join(format!("stlc-rates-{}.toml", std::process::id()));
    std::fs::write(&config, "[mpc]\nmax_moves = { q1 = 0.2 }\n").unwrap();
    let config = config.display().to_string();
    let (_, limited) = two_zone_day("rate-limit", &["--max-move", "q1=0.2"]);
    let (_, configured) = two_zone_day("rate-config", &["--config", &config]);
    // The same closed loop, but for the plan times.
    assert!(
        without_plan_times(&limited) == without_plan_times(&configured),
        "the flag and the config give different loops"
    );
    let largest = moves(&limited, "q1").into_iter().fold(0.0, f64::max);
    assert!(largest <= 0.2 + 1e-7, "largest move {largest}");
    assert!(moves(&plain, "q1").into_iter().fold(0.0, f64::max) > 0.4);
}

/// Time-varying references (do-mpc's `tvp` for a setpoint): `--references` moves the first
/// zone's setpoint from 21 to 22.5 degC at noon, and the closed loop follows it on the plant;
/// a reference for an output without a tracking term is refused with its fix.
#[test]
fn a_reference_schedule_moves_the_setpoint_during_the_run() {
    let refs = std::env::temp_dir().join(format!("stlc-refs-{}.csv", std::process::id()));
    std::fs::write(&refs, "time,t1\n0,21\n43200,21\n43201,22.5\n").unwrap();
    let refs = refs.display().to_string();
    let (out, csv) = two_zone_day("references", &["--references", &refs]);
    // The same schedule from the config file.
    let config = std::env::temp_dir().join(format!("stlc-refs-{}.toml", std::process::id()));
    std::fs::write(&config, format!("[mpc]\nreferences = {refs:?}\n")).unwrap();
    let config = config.display().to_string();
    let (_, configured) = two_zone_day("references-config", &["--config", &config]);
    assert!(without_plan_times(&csv) == without_plan_times(&configured));
    // The paper's experiment refuses it rather than ignore it.
    let (r, _) = stlc(&[
        "mpc",
        "specs/warm_water.stl",
        "--config",
        &config,
        "--no-plots",
    ]);
    assert_eq!(
        r.unwrap_err().report.code().unwrap().to_string(),
        "stlc::mpc::references_need_duration"
    );
    assert!(out.contains("softened steps: none"), "{out}");
    let rows: Vec<(f64, f64)> = column(&csv, "t")
        .into_iter()
        .zip(column(&csv, "y:t1"))
        .collect();
    let mean = |from_h: f64, to_h: f64| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|(t, _)| (from_h * 3600.0..to_h * 3600.0).contains(t))
            .map(|(_, y)| *y)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!((mean(6.0, 12.0) - 21.0).abs() < 0.05, "{}", mean(6.0, 12.0));
    assert!(
        (mean(18.0, 24.1) - 22.5).abs() < 0.05,
        "{}",
        mean(18.0, 24.1)
    );

    let stray = std::env::temp_dir().join(format!("stlc-refs-q-{}.csv", std::process::id()));
    std::fs::write(&stray, "time,q1\n0,1\n").unwrap();
    let dir = out_dir("references-stray");
    let (r, _) = stlc(&[
        "mpc",
        "specs/two_zones.stl",
        "--model",
        "models/two_zones.toml",
        "--forecast",
        "data/outside_24h.csv",
        "--duration",
        "1 h",
        "--x0",
        "16,17",
        "--track",
        "t1=21",
        "--references",
        stray.to_str().unwrap(),
        "--no-plots",
        "--out",
        &dir,
    ]);
    let e = r.unwrap_err();
    assert_eq!(e.exit_code, 2);
    assert_eq!(
        e.report.code().unwrap().to_string(),
        "stlc::mpc::reference_without_track"
    );
}
