//! The command line on an expression plant: `stlc simulate` of the single-input two-tank
//! variant against SciPy, and `stlc fit` then the Koopman MPC (`stlc mpc --predictor`) on
//! it, which holds the lower tank's level in its band.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::stlc_binary as stlc;
use std::path::PathBuf;
use std::process::Output;

const PLANT: &str = "tests/fixtures/plant/two-tanks-pump.toml";

/// The agreement required (cm): the 1e-6. `stlc simulate` prints states to 6
/// decimals, so up to 5e-7 of it is the trace's rounding.
const AGREEMENT_CM: f64 = 1e-6;

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlc-plant-expr-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A CSV's rows as numbers by column name (comment lines skipped; a cell that is not a
/// number, like a status, is NaN).
fn columns(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

#[test]
fn stlc_simulate_of_the_expression_plant_agrees_with_scipy() {
    let (header, reference) = columns(include_str!(
        "../fixtures/plant/two-tanks-pump-reference.csv"
    ));
    let (q1, qd) = (column(&header, "q1"), column(&header, "qd"));
    let (h1, h2) = (column(&header, "h1"), column(&header, "h2"));
    let mut schedule = String::from("u,w\n");
    for row in &reference[..reference.len() - 1] {
        schedule.push_str(&format!("{},{}\n", row[q1], row[qd]));
    }
    let dir = scratch("simulate");
    let inputs = dir.join("schedule.csv");
    std::fs::write(&inputs, schedule).unwrap();
    let trace = ok(&stlc(&[
        "simulate",
        "--plant",
        PLANT,
        "--x0",
        "5,2",
        "--period",
        "10 s",
        "--inputs",
        inputs.to_str().unwrap(),
    ]));
    let (th, rows) = columns(&trace);
    assert_eq!(th, ["t", "h1", "h2", "level2", "q1", "qd"]);
    assert_eq!(rows.len(), reference.len());
    let mut worst = 0.0_f64;
    for (row, r) in rows.iter().zip(&reference) {
        assert_eq!(row[0], r[0]);
        worst = worst
            .max((row[1] - r[h1]).abs())
            .max((row[2] - r[h2]).abs());
    }
    println!("stlc simulate against SciPy: max |h - h_scipy| = {worst:.3e} cm");
    assert!(worst <= AGREEMENT_CM, "{worst:.3e} cm");
}

#[test]
fn stlc_fit_and_the_koopman_mpc_run_on_the_expression_plant() {
    let dir = scratch("kmpc");
    let predictor = dir.join("predictor.json");
    let fit = ok(&stlc(&[
        "fit",
        "--plant",
        PLANT,
        "--dictionary",
        "degree:2",
        "--w0",
        "2",
        "--out",
        predictor.to_str().unwrap(),
    ]));
    assert!(fit.contains("EDMD predictor of `two-tanks-pump`"), "{fit}");
    // A horizon that covers the requirement's window and a tracking cost at the band's
    // middle (the defaults are the paper's: issue 22, fixed elsewhere).
    let out = dir.join("run");
    let run = ok(&stlc(&[
        "mpc",
        "tests/fixtures/plant/two-tanks-pump.stl",
        "--plant",
        PLANT,
        "--predictor",
        predictor.to_str().unwrap(),
        "--x0",
        "5,2",
        "--duration",
        "1800 s",
        "--forecast",
        "tests/fixtures/plant/two-tanks-pump-forecast.csv",
        "--horizon",
        "25",
        "--track",
        "level2=16",
        "--effort",
        "q1=0.001",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(run.contains("fill             satisfied"), "{run}");
    let (header, rows) = columns(&std::fs::read_to_string(out.join("signals.csv")).unwrap());
    let (t, y) = (column(&header, "t"), column(&header, "y:level2"));
    let judged: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| (600.0..=1200.0).contains(&r[t]))
        .collect();
    assert_eq!(judged.len(), 11);
    for r in judged {
        assert!(
            (15.0..=17.0).contains(&r[y]),
            "level2 = {} cm at {} s",
            r[y],
            r[t]
        );
    }
}
