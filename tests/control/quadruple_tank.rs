//! The second nonlinear case study of issue 23: Johansson's quadruple tank (two pumps, four
//! tanks, the two lower levels measured) filled to its operating point by output-only K-MPC
//! (a predictor lifted from the delayed levels and pump voltages), beside a linear
//! input-output model from the same outputs and L-MPC (the linearization at the operating
//! point, the four levels measured), each verified on the nonlinear plant by the monitor.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use stlc::experiment::{SampleVerdict, Termination, run_closed_loop, verify};
use stlc::koopman::{self, Dictionary, Quantity, Signature, Transitions};
use stlc::mpc::{InputCost, OutputCost, Tolerance};
use stlc::plant::{DisturbanceSeries, Plant};
use stlc::{CheckOptions, Mpc, MpcSettings};

const PERIOD_S: f64 = 15.0;
/// Samples of the closed loop: 10 min, of which the first 27 are judged (`settle` looks
/// 150 s + 45 s, 13 samples, ahead).
const RUN: u32 = 40;
/// The operating point P- of Johansson's paper: both pumps at 3 V.
const NOMINAL_V: [f64; 2] = [3.0, 3.0];
/// Nearly empty tanks at the start.
const X0: [f64; 4] = [2.0, 2.0, 0.5, 0.5];

fn file(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

fn plant() -> Plant {
    Plant::load(&file("plants/quadruple-tank.toml")).unwrap()
}

/// What the output-only controllers measure: the lower levels, and the pump voltages.
fn levels_only() -> Signature {
    Signature {
        name: "quadruple-tank (lower levels only)".to_owned(),
        states: vec![Quantity::new("y1", "cm"), Quantity::new("y2", "cm")],
        inputs: vec![Quantity::new("v1", "1"), Quantity::new("v2", "1")],
        disturbances: Vec::new(),
        outputs: Vec::new(),
    }
}

/// Episodes of the plant under pump voltages held for three periods, recorded as a log of the
/// lower levels and the voltages (the upper levels are never seen).
fn output_log(plant: &Plant) -> Transitions<'static> {
    let mut data = Transitions::new(levels_only().names());
    // A fixed sequence in [0, 1): the test needs no random generator, only spread.
    let mut seed = 0.5_f64;
    let mut next = || {
        seed = (seed * 9301.0 + 0.2113).fract();
        seed
    };
    for episode in 0..60 {
        let mut x = vec![16.0 * next(), 16.0 * next(), 4.0 * next(), 4.0 * next()];
        let mut v = [0.0; 2];
        for k in 0..60 {
            if k % 3 == 0 {
                v = [5.0 * next(), 5.0 * next()];
            }
            let step = plant.step_signals(&x, &v, &[0.0], PERIOD_S).unwrap();
            // A run that would overflow a tank ends there (the plant has no overflow).
            if step.x.iter().any(|h| *h > 20.0) {
                break;
            }
            data.push(
                vec![x[0], x[1]],
                v,
                Vec::new(),
                vec![step.x[0], step.x[1]],
                episode,
            )
            .unwrap();
            x = step.x;
        }
    }
    data
}

/// The operating point for `NOMINAL_V`: each tank's outflow equals its inflow (Torricelli).
fn operating_point(plant: &Plant) -> Vec<f64> {
    let (a1, a2, a3, a4) = (0.071, 0.057, 0.071, 0.057);
    let (k1, k2, g1, g2, g) = (3.33, 3.35, 0.70, 0.60, 981.0);
    let [v1, v2] = NOMINAL_V;
    let level = |flow: f64, a: f64| (flow / a).powi(2) / (2.0 * g);
    let q3 = (1.0 - g2) * k2 * v2;
    let q4 = (1.0 - g1) * k1 * v1;
    let x = vec![
        level(g1 * k1 * v1 + q3, a1),
        level(g2 * k2 * v2 + q4, a2),
        level(q3, a3),
        level(q4, a4),
    ];
    // The constants above are the plant file's: there, the point is at rest.
    let f = plant.rhs_signals(&x, &NOMINAL_V, &[0.0]).unwrap();
    assert!(f.iter().all(|d| d.abs() < 1e-12), "{f:?}");
    x
}

/// L-MPC's model, what `stlc fit --linearize --u-nominal v1=3,v2=3` builds: the plant's
/// Jacobian at the operating point, held over a period (zero-order hold), with the affine
/// term that keeps the point at rest; the four levels measured.
fn linearized(plant: &Plant) -> koopman::Predictor {
    let p = koopman::linearize_signals(plant, &NOMINAL_V, &[0.0], PERIOD_S).unwrap();
    // Its equilibrium search finds the levels of Torricelli's law.
    let op = p.fit.operating_point.as_ref().unwrap();
    for (found, exact) in op.x.iter().zip(operating_point(plant)) {
        assert!((found - exact).abs() < 1e-9, "{found} against {exact}");
    }
    p
}

/// The controllers' cost: both levels to the operating point, a little pump effort.
fn settings(plant: &Plant) -> MpcSettings {
    let xs = operating_point(plant);
    let mut settings = MpcSettings {
        horizon: 14,
        ..MpcSettings::default()
    };
    for (signal, reference) in [("y1", xs[0]), ("y2", xs[1])] {
        settings.cost.outputs.push(OutputCost {
            signal: signal.into(),
            weight: 1.0,
            reference,
        });
    }
    for input in ["v1", "v2"] {
        settings.cost.inputs.push(InputCost {
            input: input.into(),
            weight: 0.01,
        });
    }
    // As in the Van der Pol case: 1e-4 of a J near 0 is far below what the verdict needs.
    settings.cost.exact_tolerance = Tolerance(1e-4);
    settings
}

/// What one closed loop shows: the monitor's verdicts on the plant, the pump effort
/// (volt-hours, both pumps) and the median plan time.
struct Run {
    verdicts: Vec<SampleVerdict>,
    effort_vh: f64,
    median_plan_s: f64,
}

fn closed_loop(model: impl Into<stlc::mpc::PredictionModel>) -> Run {
    let plant = plant();
    let spec =
        stlc::check_file(file("specs/quadruple_tank.stl"), &CheckOptions::default()).unwrap();
    let mut mpc = Mpc::new(&spec, model, settings(&plant)).unwrap();
    assert!(mpc.warnings().is_empty(), "{:?}", mpc.warnings());
    let outcome = run_closed_loop(
        &mut mpc,
        &plant,
        &X0,
        &DisturbanceSeries::constant(&[("qd", 0.0)]),
        RUN,
        &mut (),
    )
    .unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);
    let verdicts = verify(&spec, &outcome.trace, true).unwrap();
    let mut times = outcome.trace.plan_times();
    times.sort_by(f64::total_cmp);
    Run {
        verdicts,
        effort_vh: outcome.trace.energy_hours(0) + outcome.trace.energy_hours(1),
        median_plan_s: times[times.len() / 2],
    }
}

fn show(name: &str, r: &Run) -> String {
    let v: Vec<String> = r
        .verdicts
        .iter()
        .map(|v| {
            format!(
                "{} {} ({} samples, robustness {:+.3})",
                v.name,
                if v.satisfied { "ok" } else { "VIOLATED" },
                v.samples,
                v.robustness
            )
        })
        .collect();
    format!(
        "{name}: {}; effort {:.4} V h; median plan {:.1} ms",
        v.join(", "),
        r.effort_vh,
        r.median_plan_s * 1e3
    )
}

/// Output-only K-MPC (the lower levels and their squares and product, with the levels and
/// voltages three samples back) fills the tanks into the bands and keeps them from the brim,
/// on the nonlinear plant, measuring the lower levels alone; beside it the linear input-output
/// model from the same measurements and L-MPC with all four levels measured. Measured
/// numbers: docs/case-quadruple-tank.md.
#[test]
fn the_quadruple_tank_is_filled_from_its_lower_levels_alone() {
    let plant = plant();
    let data = output_log(&plant);
    let fit = |dictionary: &str| {
        let names = levels_only().names();
        let d = Dictionary::from_spec_signals(dictionary, &names.states, &names.inputs).unwrap();
        koopman::fit_edmd(levels_only(), &d, &data, PERIOD_S).unwrap()
    };
    let koopman = fit("degree:2+delay:3");
    // y1, y2, y1^2, y1 y2, y2^2, then y1, y2, v1, v2 one to three samples back.
    assert_eq!(koopman.dim(), 5 + 3 * 4);
    let k_mpc = closed_loop(&koopman);
    let arx = closed_loop(fit("degree:1+delay:3"));
    let l_mpc = closed_loop(linearized(&plant));
    eprintln!("{}", show("K-MPC (lower levels)", &k_mpc));
    eprintln!("{}", show("linear input-output model (lower levels)", &arx));
    eprintln!("{}", show("L-MPC (all four levels)", &l_mpc));
    for r in [&k_mpc] {
        assert_eq!(r.verdicts.len(), 2);
        for v in &r.verdicts {
            assert!(v.samples > 0 && v.satisfied, "{v:?}");
        }
    }
}
