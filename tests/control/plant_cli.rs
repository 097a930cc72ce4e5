//! `stlc simulate` and `stlc fit` through the library entry point (no process).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::stlc_in_process as stlc;
use std::path::PathBuf;

use clap::Parser;
use stlc::cli::{Cli, CliError, Exit};
use stlc::koopman::{Predictor, PredictorKind};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-plant-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn code(r: &Result<Exit, CliError>) -> String {
    let e = r.as_ref().err().unwrap();
    e.report.code().map(|c| c.to_string()).unwrap_or_default()
}

#[test]
fn simulate_default_run_heats_past_40_before_420_s() {
    let (r, out) = stlc(&["simulate"]);
    assert_eq!(r.unwrap(), Exit::Success);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "t,x1,x2,x3,x4,x5,x6,y,u,w");
    assert_eq!(lines.len(), 22, "header + samples 0..=20");
    assert!(lines[1].starts_with("0,15.000000,"));
    let row7: Vec<f64> = lines[8].split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(row7[0], 420.0);
    assert!(row7[7] > 40.0 && row7[7] < 42.0, "{}", row7[7]);
    assert_eq!(row7[8], 26.5);
    assert_eq!(row7[9], 10.0);
}

#[test]
fn simulate_table_a_stays_at_ambient() {
    let (r, out) = stlc(&["simulate", "--plant", "table-a", "--duration", "2 min"]);
    assert_eq!(r.unwrap(), Exit::Success);
    let last: Vec<f64> = out
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    assert_eq!(last[0], 120.0);
    assert!((last[7] - 10.004).abs() < 1e-3);
}

#[test]
fn simulate_reads_an_input_schedule_and_writes_a_file() {
    let inputs = tmp("inputs.csv");
    std::fs::write(&inputs, "u,w\n26.5,10\n0,10\n21.2,12\n").unwrap();
    let trace = tmp("trace.csv");
    let (r, out) = stlc(&[
        "simulate",
        "--x0",
        "20,20,20,20,20,20",
        "--inputs",
        inputs.to_str().unwrap(),
        "--out",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success);
    assert!(out.is_empty());
    let text = std::fs::read_to_string(&trace).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), 5);
    assert!(rows[2].ends_with(",0,10"));
    assert!(rows[3].ends_with(",21.2,12"));
}

#[test]
fn simulate_rejects_bad_arguments() {
    let (r, _) = stlc(&["simulate", "--x0", "1,2"]);
    let e = r.as_ref().err().unwrap();
    assert_eq!(e.exit_code, 2);
    let help = e.report.help().map(|h| h.to_string()).unwrap_or_default();
    assert_eq!(
        help,
        "give one temperature for all states or 6 comma-separated values"
    );
    let (r, _) = stlc(&["simulate", "--plant", "nosuch"]);
    assert_eq!(code(&r), "stlc::plant::unknown_preset");
    assert!(Cli::try_parse_from(["stlc", "simulate", "--duration", "ten"]).is_err());
    assert!(Cli::try_parse_from(["stlc", "simulate", "--duration", "5 days"]).is_err());
    // Far more periods than fit in memory: a usage error, not an allocation panic.
    let (r, _) = stlc(&["simulate", "--duration", "1e300 s", "--period", "1e-300 s"]);
    assert_eq!(r.as_ref().err().unwrap().exit_code, 2);
    assert_eq!(code(&r), "stlc::simulate::too_many_steps");
    let (r, _) = stlc(&["simulate", "--duration", "1e12 s", "--period", "60 s"]);
    assert_eq!(code(&r), "stlc::simulate::too_many_steps");
    let bad = tmp("bad-inputs.csv");
    std::fs::write(&bad, "power\n1\n").unwrap();
    let (r, _) = stlc(&["simulate", "--inputs", bad.to_str().unwrap()]);
    assert_eq!(r.as_ref().err().unwrap().exit_code, 1);
}

#[test]
fn fit_writes_a_predictor_that_loads() {
    let out_path = tmp("edmd.json");
    let (r, out) = stlc(&[
        "fit",
        "--samples",
        "200",
        "--seed",
        "3",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success);
    assert!(
        out.contains("EDMD predictor of `reconstructed`: 16 observables"),
        "{out}"
    );
    assert!(out.contains("rank 18/18"), "{out}");
    assert!(
        out.contains("validation (20 held-out trajectories"),
        "{out}"
    );
    let p = Predictor::load(&out_path).unwrap();
    assert_eq!(p.kind, PredictorKind::Edmd);
    assert_eq!(p.fit.samples, 200);
    assert_eq!(p.fit.sampling.as_ref().unwrap().seed, 3);
    assert!(p.fit.validation.is_some());
}

#[test]
fn fit_linearize_writes_the_baseline() {
    let out_path = tmp("lin.json");
    let (r, out) = stlc(&[
        "fit",
        "--linearize",
        "--no-validate",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success);
    assert!(out.contains("linearized predictor"), "{out}");
    let p = Predictor::load(&out_path).unwrap();
    assert_eq!(p.kind, PredictorKind::Linearized);
    assert_eq!(p.dim(), 6);
    assert!(p.offset().is_some());
    assert!((p.fit.operating_point.unwrap().y - 40.0).abs() < 1e-8);
}

#[test]
fn fit_reports_bad_data_and_dictionaries() {
    // A sample count whose data could never fit in memory: a typed error, not a
    // capacity-overflow panic in the allocation.
    let pred = tmp("too-many.json");
    let (r, _) = stlc(&[
        "fit",
        "--samples",
        "18446744073709551615",
        "--out",
        pred.to_str().unwrap(),
    ]);
    assert_eq!(r.as_ref().err().unwrap().exit_code, 1);
    assert_eq!(code(&r), "stlc::koopman::too_many_samples");
    assert!(!pred.exists());

    let data = tmp("bad.csv");
    std::fs::write(
        &data,
        "x1_0,x2_0,x3_0,x4_0,x5_0,x6_0,u,x1_1,x2_1,x3_1,x4_1,x5_1,x6_1\n1,2,3\n",
    )
    .unwrap();
    let out_path = tmp("never.json");
    let (r, _) = stlc(&[
        "fit",
        "--data",
        data.to_str().unwrap(),
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::koopman::csv_columns");
    let (r, _) = stlc(&[
        "fit",
        "--dictionary",
        "degree:9",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::koopman::dictionary_spec");
    assert!(!out_path.exists());
}

#[test]
fn fit_from_a_data_file_with_its_own_dictionary() {
    // Data written by the library, read back by `--data`; a two-line dictionary file.
    let plant = stlc::plant::Plant::preset("reconstructed").unwrap();
    let data = stlc::koopman::generate(&plant, &stlc::koopman::Sampling::paper(60, 1)).unwrap();
    let path = tmp("data.csv");
    let mut f = std::fs::File::create(&path).unwrap();
    stlc::koopman::write_csv(&mut f, &plant, &data).unwrap();
    let dict = tmp("dict.txt");
    std::fs::write(&dict, "x1\nx2\nx3\nx4\nx5\nx6\nx5^2\n").unwrap();
    let out_path = tmp("fromdata.json");
    let (r, out) = stlc(&[
        "fit",
        "--data",
        path.to_str().unwrap(),
        "--dictionary",
        dict.to_str().unwrap(),
        "--no-validate",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(r.unwrap(), Exit::Success, "{out}");
    let p = Predictor::load(&out_path).unwrap();
    assert_eq!(p.dim(), 7);
    assert_eq!(p.fit.data_file.as_deref(), path.to_str());
    assert_eq!(p.fit.samples, 60);
}

/// A linearization at a point the plant cannot reach within its declared ranges (y = 100 degC
/// needs 59 kW of a 26.5 kW heat pump) is refused, naming the input and its range; the
/// reachable default point is accepted. Negative powers are refused as flags.
#[test]
fn physically_impossible_operating_points_and_inputs_are_refused() {
    let out = tmp("lin.json");
    let out = out.to_str().unwrap();
    let (r, _) = stlc(&["fit", "--linearize", "--y-nominal", "100", "--out", out]);
    assert_eq!(code(&r), "stlc::koopman::operating_point_range");
    let e = r.err().unwrap();
    let cause: String = e.report.chain().map(|c| format!("{c}\n")).collect();
    assert!(cause.contains("input `u` = 59.4"), "{cause}");
    assert!(cause.contains("[0, 26.5] kW"), "{cause}");
    assert_eq!(e.exit_code, 1);
    let (r, text) = stlc(&["fit", "--linearize", "--out", out]);
    assert!(r.is_ok(), "{text}");

    let (r, _) = stlc(&["simulate", "--u", "-50", "--duration", "120 s"]);
    assert_eq!(code(&r), "stlc::plant::out_of_range");
    assert_eq!(r.err().unwrap().exit_code, 2);
    let (r, _) = stlc(&["simulate", "--x0", "1e6", "--duration", "120 s"]);
    assert_eq!(code(&r), "stlc::plant::out_of_range");
}

/// A predictor whose states carry the plant's names in another unit (K against degC) is
/// refused before the loop: the controller would read 40 degC as 40 K.
#[test]
fn a_predictor_in_other_units_than_the_plant_is_refused() {
    let file = tmp("lin_units.json");
    let path = file.to_str().unwrap();
    let (r, _) = stlc(&["fit", "--linearize", "--out", path]);
    assert!(r.is_ok());
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    json["state_units"] = serde_json::json!(["K", "K", "K", "K", "K", "K"]);
    std::fs::write(&file, json.to_string()).unwrap();
    let out = tmp("units_out");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");
    let (r, _) = stlc(&[
        "mpc",
        spec,
        "--predictor",
        path,
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), "stlc::experiment::state_unit_mismatch");
    let message = r.err().unwrap().report.to_string();
    assert_eq!(
        message,
        "state `x1` is in K in the predictor but in degC in the plant"
    );
    assert!(!out.exists());
}
