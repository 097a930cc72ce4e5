//! Model and predictor file errors as a user sees them (snapshots of the plain, colourless
//! miette rendering): a missing key, NaN, truncated JSON, a wrong matrix shape, a missing file,
//! a directory given as a file. Each names the file and the key or the line. Then the exit
//! codes of `stlc mpc` for bad `--predictor` and `--plant` values (2 for I/O, 1 for content),
//! and a continuous-time model sampled by zero-order hold.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use crate::common::render;
use stlc::LinearModel;
use stlc::koopman::Predictor;

const GOOD: &str = r#"schema = "stlc.model"
version = 1
period_s = 60.0
inputs = [{ name = "q1", unit = "kW" }, { name = "q2", unit = "kW" }]
states = [{ name = "t1", unit = "degC" }, { name = "t2", unit = "degC" }]
disturbances = [{ name = "t_out", unit = "degC" }]
a = [[0.9, 0.05], [0.05, 0.9]]
b = [[0.02, 0.0], [0.0, 0.02]]
e = [[0.05], [0.05]]
"#;

/// A small predictor file (two states, the identity dictionary).
const PREDICTOR: &str = r#"{
  "schema": "stlc.predictor",
  "version": 1,
  "kind": "linearized",
  "period_s": 60.0,
  "state_names": ["x1", "x2"],
  "state_units": ["degC", "degC"],
  "input": {"name": "u", "unit": "kW"},
  "disturbance": {"name": "w", "unit": "degC"},
  "output": {"name": "y", "unit": "degC", "coefficients": [0.0, 1.0]},
  "observable_names": ["x1", "x2"],
  "observables": [[1, 0], [0, 1]],
  "a": [
    [0.9, 0.05],
    [0.05, 0.9]
  ],
  "b_u": [0.1, 0.0],
  "b_d": [0.05, 0.05],
  "c": [
    [1.0, 0.0],
    [0.0, 1.0]
  ],
  "offset": null,
  "fit": {"plant": "hand", "samples": 0, "constant_disturbance": false}
}
"#;

#[test]
fn a_good_model_loads_and_defaults_the_optional_parts() {
    let m = LinearModel::from_toml(GOOD, "zones.toml").unwrap();
    assert_eq!(m.state_dim(), 2);
    assert_eq!(m.signals().outputs, m.signals().states);
    assert_eq!(m.matrices().c, nalgebra::DMatrix::identity(2, 2));
    assert_eq!(m.matrices().f, nalgebra::DVector::zeros(2));
    let json = r#"{"schema": "stlc.model", "version": 1, "period_s": 1.0,
        "inputs": [{"name": "u", "unit": ""}], "states": [{"name": "x", "unit": ""}],
        "a": [[0.5]], "b": [[1.0]]}"#;
    let j = LinearModel::from_json(json, "m.json").unwrap();
    assert_eq!(j.matrices().b[(0, 0)], 1.0);
}

#[test]
fn rendered_model_file_errors() {
    let toml = |text: &str| render(&LinearModel::from_toml(text, "zones.toml").unwrap_err());
    let json_text = r#"{"schema": "stlc.model", "version": 1, "period_s": 60.0,
  "states": [{"name": "t1", "unit": "degC"}],
  "a": [[0.9]"#;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests");
    let cases: Vec<(&str, String)> = vec![
        (
            "missing key",
            toml(&GOOD.replace("a = [[0.9, 0.05], [0.05, 0.9]]\n", "")),
        ),
        ("NaN", toml(&GOOD.replace("[0.0, 0.02]]", "[nan, 0.02]]"))),
        (
            "wrong matrix shape",
            toml(&GOOD.replace("[0.05, 0.9]]", "[0.05, 0.9, 0.1]]")),
        ),
        (
            "wrong number of rows",
            toml(&GOOD.replace("e = [[0.05], [0.05]]", "e = [[0.05]]")),
        ),
        (
            "value of the wrong type",
            toml(&GOOD.replace("60.0", "\"60 s\"")),
        ),
        (
            "truncated JSON",
            render(&LinearModel::from_json(json_text, "zones.json").unwrap_err()),
        ),
        (
            "missing file",
            render(&LinearModel::load("tests/no/such/zones.toml").unwrap_err()),
        ),
        (
            "directory as file",
            render(&LinearModel::load(dir).unwrap_err()).replace(dir, "[TESTS]"),
        ),
    ];
    let text: String = cases
        .iter()
        .map(|(name, r)| format!("----- {name}\n{r}\n"))
        .collect();
    insta::assert_snapshot!(text);
}

#[test]
fn rendered_predictor_file_errors() {
    assert!(Predictor::from_json(PREDICTOR, "predictor.json").is_ok());
    let parse = |text: &str| render(&Predictor::from_json(text, "predictor.json").unwrap_err());
    let missing_key = PREDICTOR.replace("  \"b_u\": [0.1, 0.0],\n", "");
    let nan = PREDICTOR.replace("[0.05, 0.05]", "[NaN, 0.05]");
    let short_row = PREDICTOR.replace("[0.05, 0.9]", "[0.05]");
    let truncated = &PREDICTOR[..PREDICTOR.find("\"b_u\"").unwrap()];
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests");
    let cases: Vec<(&str, String)> = vec![
        ("missing key", parse(&missing_key)),
        ("NaN", parse(&nan)),
        ("truncated JSON", parse(truncated)),
        ("wrong matrix shape", parse(&short_row)),
        (
            "missing file",
            render(
                &Predictor::load(std::path::Path::new("tests/no/such/predictor.json")).unwrap_err(),
            ),
        ),
        (
            "directory as file",
            render(&Predictor::load(std::path::Path::new(dir)).unwrap_err())
                .replace(dir, "[TESTS]"),
        ),
    ];
    let text: String = cases
        .iter()
        .map(|(name, r)| format!("----- {name}\n{r}\n"))
        .collect();
    insta::assert_snapshot!(text);
}

fn mpc_exit(args: &[&str]) -> (u8, String) {
    let mut argv = vec![
        "stlc",
        "mpc",
        concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl"),
        "--no-plots",
    ];
    argv.extend_from_slice(args);
    let cli = <stlc::cli::Cli as clap::Parser>::try_parse_from(argv).unwrap();
    let err = stlc::cli::run(&cli, &mut Vec::new()).unwrap_err();
    (err.exit_code, render(err.report.as_ref()))
}

#[test]
fn exit_codes_of_bad_predictor_and_plant_arguments() {
    let scratch = std::env::temp_dir().join(format!("stlc-model-files-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let out = scratch.join("out");
    let out = out.to_str().unwrap();
    let bad = scratch.join("bad.json");
    std::fs::write(&bad, "{\"schema\": ").unwrap();

    let (code, text) = mpc_exit(&["--predictor", "no/such/predictor.json", "--out", out]);
    assert_eq!(code, 2, "{text}");
    assert!(
        text.contains("no/such/predictor.json") && text.contains("No such file"),
        "{text}"
    );
    let (code, text) = mpc_exit(&["--predictor", scratch.to_str().unwrap(), "--out", out]);
    assert_eq!(code, 2, "{text}");
    let (code, text) = mpc_exit(&["--predictor", bad.to_str().unwrap(), "--out", out]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("line 1, column"), "{text}");
    let (code, text) = mpc_exit(&["--plant", "no-such-plant", "--out", out]);
    assert_eq!(code, 2, "{text}");
    assert!(!text.contains("step 0"), "{text}");
    assert!(text.contains("no-such-plant"), "{text}");
}

/// `x' = -x / tau + u / c` held over h: the exact sampled system, to rounding.
#[test]
fn a_continuous_time_model_is_sampled_by_zero_order_hold() {
    let (tau, cap, h) = (600.0_f64, 2.0_f64, 60.0_f64);
    let text = format!(
        "schema = \"stlc.model\"\nversion = 1\ntime = \"continuous\"\nperiod_s = {h}\n\
         inputs = [{{ name = \"q\", unit = \"kW\" }}]\nstates = [{{ name = \"t\", unit = \"degC\" }}, {{ name = \"s\", unit = \"degC\" }}]\n\
         a = [[{}, 0.0], [0.0, -0.001]]\nb = [[{}], [0.0]]\nf = [0.0, 0.01]\n",
        -1.0 / tau,
        1.0 / cap
    );
    let m = LinearModel::from_toml(&text, "room.toml").unwrap();
    let ad = (-h / tau).exp();
    assert!((m.matrices().a[(0, 0)] - ad).abs() < 1e-12);
    assert!((m.matrices().b[(0, 0)] - tau / cap * (1.0 - ad)).abs() < 1e-9);
    // The held affine term of the second state: int_0^h e^{-0.001 s} ds * 0.01.
    let f_expected = 0.01 * (1.0 - (-0.001 * h).exp()) / 0.001;
    assert!((m.matrices().f[1] - f_expected).abs() < 1e-12);
    assert!((m.matrices().a[(1, 1)] - (-0.001 * h).exp()).abs() < 1e-12);
}
