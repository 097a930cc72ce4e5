//! The paper's closed loop on the `calibrated` plant through the library API: after 420 s the
//! heat pump cycles (at least one off/on switch) and the sampled output stays between 40 and
//! 45 degC, as in the paper's Section 4.2; with and without the depth-growing tightening
//! (docs/experiments.md, "Three plants side by side").
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use stlc::check::{CheckOptions, check_source};
use stlc::experiment::setup;
use stlc::experiment::trace::{ClosedLoopTrace, StepStatus};
use stlc::experiment::verify::verify;
use stlc::experiment::{Experiment, ExperimentConfig, InfeasibilityPolicy, Termination};
use stlc::hir::Spec;
use stlc::span::Source;

const WARM_WATER: &str = include_str!("../../specs/warm_water.stl");
/// phi1's window starts here (the spec's `t_start`).
const T_START_S: f64 = 420.0;
/// The paper's band: "the output is fluctuated in the range between 40 and 45 degC".
const Y_BAND: (f64, f64) = (40.0, 45.0);
/// The upper end of `off` in the spec (kW): an input below it is the pump stopped.
const U_OFF_MAX: f64 = 0.01;
/// The tightening growth (degC per prediction step) of the tightened run. The 0.002 that
/// keeps every step of the `reconstructed` loop feasible is too small here: the Koopman
/// predictor misses the drop of an off minute by at least 11 mK, so the sample after the first
/// off minute lands below 40 degC and the run stops at step 13 (docs/experiments.md). Of the
/// growths tried (0.002, 0.005, 0.01, 0.02, 0.05), 0.01 is the smallest that lets both
/// controllers run every step feasibly.
const CALIBRATED_GROWTH: f64 = 0.01;

fn spec() -> Spec {
    let src = Source::new("warm_water.stl", WARM_WATER);
    let checked = check_source(&src, &CheckOptions::default());
    checked
        .spec
        .unwrap_or_else(|| panic!("{}", checked.diagnostics.render_plain(&src)))
}

/// The applied inputs (the final, planned one excluded) and sampled outputs from `T_START_S`.
fn after_start(trace: &ClosedLoopTrace) -> (Vec<bool>, Vec<f64>) {
    let from: Vec<_> = trace.steps.iter().filter(|s| s.t_s >= T_START_S).collect();
    let on = from
        .iter()
        .filter(|s| s.status != StepStatus::Planned)
        .map(|s| s.u[0] >= U_OFF_MAX)
        .collect();
    (on, from.iter().map(|s| s.y[0]).collect())
}

/// The closed loop from 15 degC with the given policy and growth; K-MPC, the paper's
/// settings otherwise.
fn check_cycling(policy: InfeasibilityPolicy, margin_growth: f64) {
    let mut config = ExperimentConfig::default();
    config.plant.name = Some("calibrated".to_owned());
    config.mpc.settings.policy = policy;
    config.mpc.settings.margin_growth = margin_growth;
    let plant = setup::load_plant(&config).unwrap();
    let predictor = setup::fit_default_koopman(&plant, &config).unwrap();
    let exp = Experiment::new(&spec(), plant, predictor, config).unwrap();
    let outcome = exp.run(&[15.0; 6]).unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);

    let (on, y) = after_start(&outcome.trace);
    let switches = on.windows(2).filter(|w| w[0] != w[1]).count();
    let off_then_on = on.windows(2).any(|w| !w[0] && w[1]);
    println!("growth {margin_growth}: inputs on {on:?}, y {y:?}");
    assert!(
        switches >= 2 && off_then_on,
        "no off/on switch after {T_START_S} s: {on:?}"
    );
    assert!(
        y.iter().all(|v| (Y_BAND.0..=Y_BAND.1).contains(v)),
        "sampled y after {T_START_S} s leaves [{}, {}]: {y:?}",
        Y_BAND.0,
        Y_BAND.1
    );
    let verdicts = verify(exp.spec(), &outcome.trace, false).unwrap();
    for v in &verdicts {
        assert!(v.satisfied, "{} violated: {}", v.name, v.robustness);
    }
}

#[test]
fn calibrated_plant_cycles_between_40_and_45() {
    check_cycling(InfeasibilityPolicy::Soften, 0.0);
}

#[test]
fn calibrated_plant_cycles_with_the_tightening() {
    check_cycling(InfeasibilityPolicy::Stop, CALIBRATED_GROWTH);
}

/// Table 2 on `calibrated` through the CLI (84 closed loops, 18-27 s in release on the
/// shared 2-core machine, so ignored): the first-step criterion agrees with the paper in every
/// cell for both controllers, as does the plant-side verdict of the K-MPC. The tank factor
/// was fitted to make the first column agree (docs/plant.md), so this anchors the fit, it
/// does not validate it. Run with
/// `cargo test --release --test control mpc_calibrated -- --ignored`.
#[test]
#[ignore = "84 closed loops, 18-27 s in release"]
fn calibrated_table2_agrees_with_the_paper() {
    use clap::Parser;
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");
    let out = std::env::temp_dir().join(format!("stlc-calibrated-sweep-{}", std::process::id()));
    let cli = stlc::cli::Cli::try_parse_from([
        "stlc",
        "sweep",
        spec,
        "--plant",
        "calibrated",
        "--compare-linear",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let mut stdout = Vec::new();
    assert_eq!(
        stlc::cli::run(&cli, &mut stdout).unwrap(),
        stlc::cli::Exit::Success
    );
    let agreement = |suffix: &str, criterion: &str| -> u64 {
        let path = out.join(format!("table2{suffix}.json"));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        json["agreement"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["criterion"] == criterion)
            .unwrap()["agree"]
            .as_u64()
            .unwrap()
    };
    assert_eq!(agreement("", "k0_feasible"), 42);
    assert_eq!(agreement("", "plant_satisfied"), 42);
    assert_eq!(agreement("_linear", "k0_feasible"), 42);
}
