//! The paper's closed loop through the library API: check the spec, pick the plant, fit the
//! Koopman predictor, compile the experiment, run the receding horizon with an observer, verify
//! the plant trace with the monitor.
//!
//! `cargo run --release --example warm_water` (no files needed besides `specs/warm_water.stl`).

use std::process::ExitCode;

use stlc::check::{CheckOptions, check_source};
use stlc::mpc::setup::{self, PredictorChoice};
use stlc::mpc::summary::summarize;
use stlc::mpc::{Experiment, ExperimentConfig, Observer, StepRecord, report};
use stlc::span::Source;

/// Prints one line per step as the loop runs.
struct Progress;

impl Observer for Progress {
    fn observe(&mut self, r: &StepRecord) {
        println!(
            "t = {:>5} s  y = {:>7.3} degC  u = {:>7.3} kW  [{}]",
            r.t_s,
            r.y,
            r.u,
            r.status.label()
        );
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("{e:?}");
            ExitCode::from(2)
        }
    }
}

fn run() -> miette::Result<bool> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warm_water.stl");
    let text = std::fs::read_to_string(path).map_err(|e| miette::miette!("{path}: {e}"))?;
    let source = Source::new(path, text);
    let checked = check_source(&source, &CheckOptions::default());
    let Some(spec) = checked.spec else {
        return Err(checked.diagnostics.into_report(&source));
    };

    // The paper's settings: h = 60 s, Np = 10, Q = 1, R = 10, x0 = 15 degC, w = 10 degC.
    let config = ExperimentConfig::default();
    let plant = setup::load_plant(&config)?;
    let (predictor, label) =
        setup::predictor_for(&PredictorChoice::Configured, &plant, &config, spec.period_s)?;
    let x0 = config.plant.x0.resolve(plant.dim())?;
    let experiment = Experiment::new(spec, plant, predictor, config)?;

    let outcome = experiment.controller(x0)?.run(&mut Progress)?;
    let summary = summarize(&experiment, &outcome, path, &label)?;
    print!("{}", report::render_summary(&summary, "K-MPC"));
    Ok(summary.all_satisfied())
}
