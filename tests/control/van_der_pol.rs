//! Output-only K-MPC (issue 23, item 3): the Van der Pol oscillator controlled from its
//! measured position alone, through a Koopman predictor lifted from delayed outputs and
//! inputs (Korda and Mezic 2018), verified on the nonlinear plant by the monitor.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use nalgebra::{DMatrix, DVector};
use stlc::experiment::{SampleVerdict, Termination, run_closed_loop, verify};
use stlc::koopman::{self, Dictionary, Quantity, Signature, Transitions};
use stlc::model::{Matrices, ModelSignals};
use stlc::mpc::{InputCost, OutputCost, Tolerance};
use stlc::plant::{DisturbanceSeries, Plant};
use stlc::{CheckOptions, LinearModel, Mpc, MpcSettings};

const PERIOD_S: f64 = 0.5;

fn file(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

/// What the controller measures: the position `y`, and the force `u`.
fn outputs_only() -> Signature {
    Signature {
        name: "van-der-pol (position only)".to_owned(),
        states: vec![Quantity::new("y", "1")],
        inputs: vec![Quantity::new("u", "1")],
        disturbances: Vec::new(),
        outputs: Vec::new(),
    }
}

/// Episodes of the plant under piecewise-constant forces, recorded as an output log: the
/// position and the force at each sample, and the position at the next.
fn output_log(plant: &Plant) -> Transitions<'static> {
    let mut data = Transitions::new(outputs_only().names());
    // A fixed sequence in [0, 1): the test needs no random generator, only spread.
    let mut seed = 0.5_f64;
    let mut next = || {
        seed = (seed * 9301.0 + 0.2113).fract();
        seed
    };
    for episode in 0..60 {
        let mut x = vec![4.0 * next() - 2.0, 6.0 * next() - 3.0];
        let mut u = 0.0;
        for k in 0..60 {
            if k % 3 == 0 {
                u = 4.0 * next() - 2.0;
            }
            let step = plant.step_signals(&x, &[u], &[0.0], PERIOD_S).unwrap();
            let inside = step.x[0].abs() < 3.9 && step.x[1].abs() < 7.9;
            if !inside {
                break;
            }
            data.push(vec![x[0]], vec![u], Vec::new(), vec![step.x[0]], episode)
                .unwrap();
            x = step.x;
        }
    }
    data
}

/// The controller's tracking cost: the position to 0, a little force.
fn settings() -> MpcSettings {
    let mut settings = MpcSettings {
        horizon: 16,
        ..MpcSettings::default()
    };
    settings.cost.outputs.push(OutputCost {
        signal: "y".into(),
        weight: 1.0,
        reference: 0.0,
    });
    settings.cost.inputs.push(InputCost {
        input: "u".into(),
        weight: 0.01,
    });
    // A flat cost near rest: 1e-6 of a J near 0 takes the outer approximation past its
    // rounds; 1e-4 of it is far below anything the verdict depends on.
    settings.cost.exact_tolerance = Tolerance(1e-4);
    settings
}

/// Runs 30 s of the closed loop from the limit cycle's widest point and returns the monitor's
/// verdict on the plant and the median plan time.
fn closed_loop(model: impl Into<stlc::mpc::PredictionModel>) -> (SampleVerdict, f64) {
    let plant = Plant::load(&file("plants/van-der-pol.toml")).unwrap();
    let spec = stlc::check_file(file("specs/van_der_pol.stl"), &CheckOptions::default()).unwrap();
    let mut mpc = Mpc::new(&spec, model, settings()).unwrap();
    assert!(mpc.warnings().is_empty(), "{:?}", mpc.warnings());
    let outcome = run_closed_loop(
        &mut mpc,
        &plant,
        &[2.0, 0.0],
        &DisturbanceSeries::constant(&[("w", 0.0)]),
        60,
        &mut (),
    )
    .unwrap();
    assert_eq!(outcome.termination, Termination::HorizonReached);
    let verdicts = verify(&spec, &outcome.trace, true).unwrap();
    let [settle] = verdicts.as_slice() else {
        panic!("{verdicts:?}")
    };
    let mut times = outcome.trace.plan_times();
    times.sort_by(f64::total_cmp);
    (settle.clone(), times[times.len() / 2])
}

/// Output-only K-MPC (cubic observables of the position, positions and forces three samples
/// back) and the plain input-output model (linear, four samples back) both bring the
/// oscillator to rest on the nonlinear plant, measuring the position alone; L-MPC (the
/// linearization at the origin) needs the whole state. Measured numbers: docs/koopman.md.
#[test]
fn van_der_pol_is_brought_to_rest_from_its_position_alone() {
    let plant = Plant::load(&file("plants/van-der-pol.toml")).unwrap();
    let data = output_log(&plant);
    let fit = |dictionary: &str| {
        let d = Dictionary::from_spec_signals(dictionary, &["y".to_owned()], &["u".to_owned()])
            .unwrap();
        koopman::fit_edmd(outputs_only(), &d, &data, PERIOD_S).unwrap()
    };
    let koopman = fit("degree:3+delay:3");
    // The lift: y, y^2, y^3, then y and u one to three samples back.
    assert_eq!(koopman.dim(), 3 + 3 * 2);
    let (k_mpc, k_ms) = closed_loop(&koopman);
    let (arx, arx_ms) = closed_loop(fit("degree:1+delay:4"));
    // L-MPC: x' = A x + B u at the origin (mu = 1), the state measured.
    let linearized = LinearModel::from_continuous(
        PERIOD_S,
        ModelSignals {
            inputs: vec![Quantity::new("u", "1")],
            states: vec![Quantity::new("x1", "1"), Quantity::new("x2", "1")],
            outputs: vec![Quantity::new("y", "1")],
            disturbances: vec![Quantity::new("w", "1")],
        },
        Matrices {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 1.0]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            e: DMatrix::zeros(2, 1),
            f: DVector::zeros(2),
            c: DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            d: DMatrix::zeros(1, 1),
            g: DVector::zeros(1),
        },
    )
    .unwrap();
    let (l_mpc, l_ms) = closed_loop(linearized);
    eprintln!(
        "K-MPC (outputs) {k_mpc:?} median {:.2} ms; ARX {arx:?} {:.2} ms; L-MPC (state) {l_mpc:?} {:.2} ms",
        k_ms * 1e3,
        arx_ms * 1e3,
        l_ms * 1e3
    );
    for v in [&k_mpc, &arx] {
        assert!(v.samples > 0 && v.satisfied, "{v:?}");
    }
}
