//! `stlc fit` on a plant that is not the paper's (the two-zone building: two inputs, two
//! outputs), from its plant file and from logs; the rendered errors of bad logs and missing
//! ranges (each names the file, line and column, or the signal).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::{render, render_at};

/// A report width no message line reaches.
const UNWRAPPED: usize = 1000;
use crate::common::stlc_in_process as stlc;
use std::path::PathBuf;

use miette::Diagnostic;
use stlc::cli::{CliError, Exit};
use stlc::koopman::{self, DataSource, Dictionary, FitOptions, LogOptions, Predictor};
use stlc::plant::Plant;

const TWO_ZONES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/plants/two-zones.toml");

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-koopman-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn code(r: &Result<Exit, CliError>) -> String {
    let e = r.as_ref().err().unwrap();
    e.report.code().map(|c| c.to_string()).unwrap_or_default()
}

#[test]
fn fit_works_on_the_two_zone_plant_file() {
    let out = tmp("two-zones-degree2.json");
    let (r, text) = stlc(&[
        "fit",
        "--plant",
        TWO_ZONES,
        "--dictionary",
        "degree:2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success);
    assert!(
        text.starts_with("EDMD predictor of `two-zones`: 5 observables"),
        "{text}"
    );
    assert!(
        text.contains("100 episodes of 100 periods, steps excitation"),
        "{text}"
    );
    assert!(
        text.contains("q1 in [0.000000, 4.000000] (declared)"),
        "{text}"
    );
    assert!(
        text.contains("t1 in [-50.000000, 107.058824] (equilibria"),
        "{text}"
    );
    assert!(
        text.contains("20 held-out episodes, 80 used for training"),
        "{text}"
    );
    let p = Predictor::load(&out).unwrap();
    let inputs: Vec<&str> = p
        .model()
        .signals()
        .inputs
        .iter()
        .map(|q| q.name.as_str())
        .collect();
    assert_eq!(inputs, ["q1", "q2"]);
    assert_eq!(p.dim(), 5);
    assert_eq!(p.b().shape(), (5, 2));
    // The file spells several inputs as `inputs` and `b`, and keeps the design.
    let json = std::fs::read_to_string(&out).unwrap();
    assert!(
        json.contains("\"inputs\": [") && json.contains("\"b\": [") && !json.contains("\"b_u\"")
    );
    assert_eq!(p.fit.excitation.as_ref().unwrap().episodes, 100);
}

#[test]
fn fit_options_reach_the_design_and_the_period() {
    let out = tmp("two-zones-prbs.json");
    let (r, text) = stlc(&[
        "fit",
        "--plant",
        TWO_ZONES,
        "--dictionary",
        "degree:1",
        "--period",
        "10 min",
        "--excitation",
        "prbs",
        "--episodes",
        "10",
        "--episode-length",
        "20",
        "--range",
        "t_out=-10,20",
        "--ridge",
        "1e-12",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{text}");
    let p = Predictor::load(&out).unwrap();
    assert_eq!(p.period_s(), 600.0);
    let d = p.fit.excitation.as_ref().unwrap();
    assert_eq!((d.episodes, d.length), (10, 20));
    assert_eq!((d.disturbances[0].lo, d.disturbances[0].hi), (-10.0, 20.0));
    assert_eq!(p.fit.ridge, Some(1e-12));
    assert!(
        text.contains("t_out in [-10.000000, 20.000000] (--range)"),
        "{text}"
    );
}

#[test]
fn fit_reads_a_log_with_episodes() {
    let plant = Plant::load(TWO_ZONES).unwrap();
    let mut opts = koopman::DesignOptions::new(koopman::Excitation::Steps, 1, 600.0);
    opts.episodes = 6;
    opts.length = 20;
    let design = koopman::EpisodeDesign::for_plant(&plant, &opts).unwrap();
    let data = koopman::generate_episodes(&plant, &design).unwrap();
    let log = tmp("log.csv");
    let mut f = std::fs::File::create(&log).unwrap();
    koopman::write_log(&mut f, &data, 600.0).unwrap();
    let out = tmp("from-log.json");
    let (r, text) = stlc(&[
        "fit",
        "--plant",
        TWO_ZONES,
        "--data",
        log.to_str().unwrap(),
        "--dictionary",
        "degree:1",
        "--holdout",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{text}");
    let p = Predictor::load(&out).unwrap();
    // The period comes from the log's `time` column.
    assert_eq!(p.period_s(), 600.0);
    assert_eq!(p.fit.training_episodes, Some(3));
    assert_eq!(p.fit.validation.as_ref().unwrap().trajectories, 3);
    assert_eq!(p.fit.samples, 60);
}

#[test]
fn a_missing_range_is_named_with_its_fix() {
    let text = std::fs::read_to_string(TWO_ZONES).unwrap().replacen(
        "range = [0, 4] # off to the rated power",
        "",
        1,
    );
    let plant = tmp("no-range.toml");
    std::fs::write(&plant, text).unwrap();
    let out = tmp("never.json");
    let args = [
        "fit",
        "--plant",
        plant.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let (r, _) = stlc(&args);
    assert_eq!(code(&r), "stlc::koopman::no_range");
    let e = r.unwrap_err();
    let shown = render(e.report.as_ref());
    insta::assert_snapshot!(shown);
    // The flag it suggests fixes it.
    let mut with_range = args.to_vec();
    with_range.extend([
        "--range",
        "q1=0,4",
        "--episodes",
        "5",
        "--episode-length",
        "10",
    ]);
    let (r, _) = stlc(&with_range);
    assert_eq!(r.unwrap(), Exit::Success);
    let mut unknown = args.to_vec();
    unknown.extend(["--range", "q3=0,4"]);
    assert_eq!(code(&stlc(&unknown).0), "stlc::koopman::unknown_signal");
}

#[test]
fn bad_logs_name_the_file_line_and_column() {
    let plant = Plant::load(TWO_ZONES).unwrap();
    let read = |text: &str| {
        koopman::read_data_from(text.as_bytes(), "log.csv", &plant, &LogOptions::default())
    };
    let header = "episode,time,t1,t2,q1,q2,t_out";
    let rows = [
        "0,0,20,19,1,2,5",
        "0,600,20.5,19.2,1,2,5",
        "0,1200,20.9,19.5,1,2,5",
    ];
    let good = format!("{header}\n{}\n", rows.join("\n"));
    assert_eq!(read(&good).unwrap().data.len(), 2);
    let gap = good.replace("0,1200,", "0,1800,");
    let nan = good.replace("20.5,19.2", "20.5,NaN");
    let text = good.replace("20.5,19.2", "20.5,warm");
    let missing = good.replace(",q2,", ",").replace(",1,2,", ",1,");
    let duplicate = good.replacen("t_out", "t1", 1);
    let backwards = good.replace("0,1200,", "0,300,");
    let few = koopman::fit(
        &plant,
        &FitOptions::new(
            Dictionary::up_to_degree(2, 2),
            DataSource::Given {
                data: read(&good).unwrap().data,
                file: "log.csv".to_owned(),
                period_s: 600.0,
            },
        ),
    )
    .unwrap_err();
    let cases: Vec<(&str, String)> = vec![
        ("gap in the time grid", render(&read(&gap).unwrap_err())),
        ("time going back", render(&read(&backwards).unwrap_err())),
        ("nan", render(&read(&nan).unwrap_err())),
        ("not a number", render(&read(&text).unwrap_err())),
        ("missing column", render(&read(&missing).unwrap_err())),
        ("duplicate column", render(&read(&duplicate).unwrap_err())),
        ("too few samples for the dictionary", render(&few)),
        (
            "one episode cannot be split",
            render(
                &koopman::fit(
                    &plant,
                    &FitOptions {
                        holdout: Some(0.2),
                        ..FitOptions::new(
                            Dictionary::identity(2),
                            DataSource::Given {
                                data: read(&good).unwrap().data,
                                file: "log.csv".to_owned(),
                                period_s: 600.0,
                            },
                        )
                    },
                )
                .unwrap_err(),
            ),
        ),
    ];
    let text: String = cases
        .iter()
        .map(|(name, r)| format!("----- {name}\n{r}\n"))
        .collect();
    insta::assert_snapshot!(text);
}

#[test]
fn the_log_period_must_match_a_given_one() {
    let plant = Plant::load(TWO_ZONES).unwrap();
    let text = "time,t1,t2,q1,q2,t_out\n0,20,19,1,2,5\n60,20.5,19.2,1,2,5\n";
    let opts = LogOptions {
        period_s: Some(600.0),
        default_w: None,
    };
    let err = koopman::read_data_from(text.as_bytes(), "log.csv", &plant, &opts).unwrap_err();
    assert_eq!(
        err.code().unwrap().to_string(),
        "stlc::koopman::log_time_grid"
    );
    // A missing disturbance column is taken from the default when one is given.
    let no_w = "t1,t2,q1,q2\n20,19,1,2\n20.5,19.2,1,2\n";
    let opts = LogOptions {
        period_s: None,
        default_w: Some(7.0),
    };
    let log = koopman::read_data_from(no_w.as_bytes(), "log.csv", &plant, &opts).unwrap();
    assert_eq!(log.data.w.to_rows(), vec![vec![7.0]]);
    assert_eq!(log.period_s, None);
}

#[test]
fn the_linearized_baseline_needs_one_input() {
    let out = tmp("lin.json");
    let (r, _) = stlc(&[
        "fit",
        "--plant",
        TWO_ZONES,
        "--linearize",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::koopman::linearize_signals");
}

const VAN_DER_POL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/plants/van-der-pol.toml");

/// A log of the Van der Pol oscillator that records the position `y` and the force `u`
/// only (no velocity, no disturbance column): 8 episodes of 20 samples at 0.5 s.
/// The log in a file of its own per test (`name`): tests run in parallel, and one rewriting a
/// shared file would truncate it under another's reader.
fn position_log(name: &str) -> PathBuf {
    let plant = Plant::load(VAN_DER_POL).unwrap();
    let mut text = String::from("time,episode,y,u\n");
    for episode in 0..8 {
        let mut x = vec![-1.5 + 0.4 * f64::from(episode), 1.0];
        for k in 0..=20 {
            // A force that changes every 3 samples, spread over [-2, 2].
            let u = 2.0 * ((f64::from(k / 3) * 1.7 + f64::from(episode)).sin());
            text.push_str(&format!("{},{episode},{},{u}\n", f64::from(k) * 0.5, x[0]));
            x = plant.step_signals(&x, &[u], &[0.0], 0.5).unwrap().x;
        }
    }
    let log = tmp(&format!("{name}.csv"));
    std::fs::write(&log, text).unwrap();
    log
}

/// Output-only fitting from the command line: `--measured y` fits a predictor over the
/// position alone, lifted with its delays and the force's, from a log without the velocity.
#[test]
fn fit_measured_fits_a_log_of_the_outputs_alone() {
    let log = position_log("fit_measured_fits_a_log_of_the_outputs_alone");
    let out = tmp("position.json");
    let (r, text) = stlc(&[
        "fit",
        "--plant",
        VAN_DER_POL,
        "--data",
        log.to_str().unwrap(),
        "--measured",
        "y",
        "--dictionary",
        "degree:1+delay:3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{text}");
    let p = Predictor::load(&out).unwrap();
    let sig = p.signature();
    let names = |q: &[koopman::Quantity]| q.iter().map(|q| q.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&sig.states), ["y"]);
    assert_eq!(names(&sig.inputs), ["u"]);
    // The log records no disturbance: the predictor has none.
    assert!(sig.disturbances.is_empty());
    // y, then y and u one to three samples back.
    assert_eq!(p.dim(), 1 + 3 * 2);
    assert_eq!(p.period_s(), 0.5);
    // Every fifth episode held out: 1 of 8; the first 3 samples of each have no past.
    assert_eq!(p.fit.training_episodes, Some(7));
    assert_eq!(p.fit.samples, 7 * (20 - 3));
    assert!(p.fit.validation.is_some());
}

#[test]
fn fit_measured_names_unknown_signals_and_needs_a_log() {
    let log = position_log("fit_measured_names_unknown_signals_and_needs_a_log");
    let out = tmp("never-measured.json");
    let (r, _) = stlc(&[
        "fit",
        "--plant",
        VAN_DER_POL,
        "--data",
        log.to_str().unwrap(),
        "--measured",
        "speed",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::koopman::unknown_measured");
    insta::assert_snapshot!(render(r.unwrap_err().report.as_ref()));
    let (r, _) = stlc(&[
        "fit",
        "--plant",
        VAN_DER_POL,
        "--measured",
        "y",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::koopman::measured_needs_data");
}

const QUADRUPLE_TANK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/plants/quadruple-tank.toml");

/// `--linearize` with several inputs: every nominal input by name; the equilibrium and the
/// per-signal operating point are in the file.
#[test]
fn the_linearized_baseline_of_a_plant_with_two_inputs_takes_them_by_name() {
    let out = tmp("qt-lin.json");
    let args = |nominal: &'static str| {
        [
            "fit",
            "--plant",
            QUADRUPLE_TANK,
            "--linearize",
            "--u-nominal",
            nominal,
            "--period",
            "15 s",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(str::to_owned)
    };
    let run_args = |a: [String; 10]| stlc(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (r, text) = run_args(args("v2=3,v1=3"));
    assert_eq!(r.unwrap(), Exit::Success, "{text}");
    let p = Predictor::load(&out).unwrap();
    let op = p.fit.operating_point.as_ref().unwrap();
    assert_eq!(op.inputs, [3.0, 3.0]);
    assert_eq!(op.disturbances, [0.0]);
    assert_eq!(p.b().shape(), (4, 2));
    // The equilibrium is a fixed point of the affine model.
    let z = p.lift(&op.x).unwrap();
    let next = p.step(&z, &op.inputs, &op.disturbances).unwrap();
    assert!((next - z).amax() < 1e-9);
    let (r, _) = run_args(args("v1=3"));
    assert_eq!(code(&r), "stlc::koopman::nominal_inputs");
    insta::assert_snapshot!(render(r.unwrap_err().report.as_ref()));
}

/// `--ridge auto` fits every candidate on the same data, validates each on the held-out
/// episodes and keeps the best; without a validation it is refused.
#[test]
fn ridge_auto_keeps_the_best_validated_candidate() {
    let log = position_log("ridge_auto_keeps_the_best_validated_candidate");
    let out = tmp("ridge-auto.json");
    let (r, text) = stlc(&[
        "fit",
        "--plant",
        VAN_DER_POL,
        "--data",
        log.to_str().unwrap(),
        "--measured",
        "y",
        "--dictionary",
        "degree:3+delay:2",
        "--ridge",
        "auto",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{text}");
    assert!(
        text.contains("ridge auto (validation score per lambda): 0e0: "),
        "{text}"
    );
    let p = Predictor::load(&out).unwrap();
    // The kept predictor's own score is the smallest of the trials: refit every candidate.
    let plant = Plant::load(VAN_DER_POL).unwrap();
    let bytes = std::fs::read(&log).unwrap();
    let names = koopman::SignalNames {
        states: vec!["y".into()],
        inputs: vec!["u".into()],
        disturbances: Vec::new(),
    };
    let data = koopman::read_log_from(bytes.as_slice(), "log", &names, &LogOptions::default())
        .unwrap()
        .data;
    let signature = koopman::measured_signature(&plant, &["y".into()], &[]).unwrap();
    let opts = FitOptions {
        holdout: Some(koopman::DEFAULT_HOLDOUT),
        ..FitOptions::new(
            Dictionary::from_spec_signals("degree:3+delay:2", &names.states, &names.inputs)
                .unwrap(),
            DataSource::Given {
                data,
                file: "log".into(),
                period_s: 0.5,
            },
        )
    };
    let (best, trials) =
        koopman::fit_measured_choosing_ridge(&signature, &opts, &koopman::RIDGE_CANDIDATES)
            .unwrap();
    assert_eq!(trials.len(), koopman::RIDGE_CANDIDATES.len());
    let scores: Vec<f64> = trials.iter().filter_map(|t| t.score).collect();
    let min = scores.iter().copied().fold(f64::INFINITY, f64::min);
    let kept = trials
        .iter()
        .find(|t| t.score == Some(min))
        .map(|t| t.lambda)
        .unwrap();
    assert_eq!(best.fit.ridge, (kept > 0.0).then_some(kept));
    assert_eq!(p.fit.ridge, best.fit.ridge);
    assert_eq!(p.a(), best.a());

    let (r, _) = stlc(&[
        "fit",
        "--plant",
        VAN_DER_POL,
        "--data",
        log.to_str().unwrap(),
        "--measured",
        "y",
        "--ridge",
        "auto",
        "--no-validate",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::koopman::ridge_needs_validation");
}

/// `--centres`: the radial basis functions sit where the file says (no k-means), in the
/// states' order whatever the file's column order; every bad file is named with its line and
/// column, or with the fix.
#[test]
fn fit_places_radial_basis_functions_on_given_centres() {
    let log = position_log("fit_places_radial_basis_functions_on_given_centres");
    let centres = tmp("centres.csv");
    std::fs::write(&centres, "y\n-1.5\n0.25\n1.75\n").unwrap();
    let out = tmp("centred.json");
    let fit = |dictionary: &str, centres: &PathBuf| {
        stlc(&[
            "fit",
            "--plant",
            VAN_DER_POL,
            "--data",
            log.to_str().unwrap(),
            "--measured",
            "y",
            "--dictionary",
            dictionary,
            "--centres",
            centres.to_str().unwrap(),
            "--timings",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let (r, text) = fit("degree:1+tps:3+delay:2", &centres);
    assert_eq!(r.unwrap(), Exit::Success, "{text}");
    let p = Predictor::load(&out).unwrap();
    let rbf = p.lifting().dictionary.rbf.clone().unwrap();
    assert_eq!(rbf.centers, [[-1.5], [0.25], [1.75]]);
    assert!(rbf.scale[0] > 0.0 && rbf.is_placed());
    assert_eq!(p.dim(), 1 + 3 + 2 * 2);

    // Two states, the file's columns swapped.
    let states = ["t1".to_owned(), "t2".to_owned()];
    let read = |text: &str| koopman::read_centres_from(text.as_bytes(), "c.csv", &states);
    assert_eq!(read("t2,t1\n1,2\n3,4\n").unwrap(), [[2.0, 1.0], [4.0, 3.0]]);

    let write = |name: &str, text: &str| {
        let path = tmp(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let cases = [
        (
            "a column that is not a state",
            "degree:1+tps:3",
            write("c1.csv", "x\n1\n2\n3\n"),
        ),
        (
            "too few centres",
            "degree:1+tps:3",
            write("c2.csv", "y\n1\n2\n"),
        ),
        (
            "not a number",
            "degree:1+gauss:2",
            write("c3.csv", "y\n1\nfar\n"),
        ),
        (
            "not finite",
            "degree:1+gauss:2",
            write("c4.csv", "y\n1\ninf\n"),
        ),
        ("no radial basis functions", "degree:2", centres.clone()),
    ];
    let mut shown = String::new();
    for (name, dictionary, path) in &cases {
        let (r, _) = fit(dictionary, path);
        let e = r.unwrap_err();
        assert_eq!(e.exit_code, 1, "{name}");
        // Unwrapped, so that the temporary path (its length varies with the process id) is
        // replaced whole wherever it falls.
        let text =
            render_at(e.report.as_ref(), UNWRAPPED).replace(path.to_str().unwrap(), "<centres>");
        shown.push_str(&format!("----- {name}\n{text}\n"));
    }
    insta::assert_snapshot!(shown);
}

/// The paper's fit (`stlc fit` with every default: the reconstructed plant, its 16
/// observables, its data design and seed) is the predictor file the regression anchors of
/// DEVELOPERS.md come from: any change to its bits, from the data, the lifting or the
/// regression, shows here before it moves an anchor. So does the calibrated plant's.
#[test]
fn the_papers_fit_keeps_its_bits() {
    let out = tmp("paper.json");
    let (r, _) = stlc(&["fit", "--out", out.to_str().unwrap()]);
    assert_eq!(r.unwrap(), Exit::Success);
    insta::assert_snapshot!(std::fs::read_to_string(&out).unwrap());
    // The calibrated plant's (docs/plant.md), which `make demo`'s third loop fits.
    let out = tmp("calibrated.json");
    let (r, _) = stlc(&[
        "fit",
        "--plant",
        "calibrated",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success);
    insta::assert_snapshot!(
        "the_calibrated_plants_fit",
        std::fs::read_to_string(&out).unwrap()
    );
}
