//! The paper's closed loop through the public core API: check the spec, fit the Koopman
//! predictor, compile the controller once, then every sample measure the (simulated) plant,
//! `plan`, apply the input; verify the plant trace with the monitor at the end.
//!
//! `cargo run --release --example warm_water` (no files needed besides `specs/warm_water.stl`).

use std::process::ExitCode;

use stlc::check::CheckOptions;
use stlc::hir::{Role, SignalId};
use stlc::koopman::{self, Dictionary, FitOptions, Sampling};
use stlc::mpc::{CostSettings, InputLimit};
use stlc::{Measurement, Mpc, MpcSettings, Plant, Trace};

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
    let spec = stlc::check_file(path, &CheckOptions::default()).map_err(|e| e.report())?;

    // The paper's plant and Koopman predictor (16 observables, K = 10 000, seed 0).
    let plant = Plant::load("reconstructed")?;
    let fit = FitOptions::new(
        Dictionary::paper(),
        koopman::DataSource::Generate(Sampling::paper(10_000, 0)),
    );
    let predictor = koopman::fit(&plant, &fit)?;

    // The paper's settings: h = 60 s, Np = 10, Q = 1, R = 10, 1200 s.
    let horizon = 10;
    let settings = MpcSettings {
        horizon,
        end_s: Some(1200.0),
        cost: CostSettings::quadratic(&[("y", 1.0, 40.0)], &[("u", 10.0)]),
        input_limits: vec![InputLimit {
            input: "u".to_owned(),
            lo: 0.0,
            hi: 26.5,
        }],
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&spec, &predictor, settings)?;

    let (h, w) = (spec.period_s, 10.0);
    let mut x = vec![15.0; plant.dim()];
    let (mut ys, mut us) = (Vec::new(), Vec::new());
    for k in 0..20 {
        let decision = mpc.plan(k, &Measurement::constant(x.clone(), &[w], horizon))?;
        let u = decision
            .inputs()
            .and_then(|u| u.first().copied())
            .unwrap_or(0.0);
        // The paper's plant has one output, `y`, without feedthrough.
        let y = plant
            .outputs_of_state(&x)
            .first()
            .copied()
            .unwrap_or(f64::NAN);
        println!(
            "t = {:>5} s  y = {:>7.3} degC  u = {:>7.3} kW  [{}]",
            f64::from(k) * h,
            y,
            u,
            decision.status.label()
        );
        ys.push(y);
        us.push(u);
        x = plant.step_signals(&x, &[u], &[w], h)?.x;
    }
    // The last sample: measured, and the last plan's input held (the monitor needs one).
    ys.push(
        plant
            .outputs_of_state(&x)
            .first()
            .copied()
            .unwrap_or(f64::NAN),
    );
    us.push(us.last().copied().unwrap_or(0.0));

    let columns: Vec<(SignalId, Vec<f64>)> = spec
        .signals
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let values = match s.role {
                Role::Input => us.clone(),
                Role::Output => ys.clone(),
                _ => vec![w; ys.len()],
            };
            (SignalId(u32::try_from(i).unwrap_or(u32::MAX)), values)
        })
        .collect();
    let verdicts = stlc::evaluate(&spec, &Trace::new(columns)?)?;
    for v in &verdicts {
        println!(
            "{}: satisfied {} (robustness {:+.3})",
            v.name, v.satisfied, v.robustness
        );
    }
    Ok(verdicts.iter().all(|v| v.satisfied))
}
