//! Koopman benchmarks (issue 23), in one run: the EDMD fit of 10^5 transitions with 50
//! observables, and one `plan` of a delay-embedded (output-only) predictor.
//!
//! - `fit_1e5/tps48`: `fit_edmd` of 10^5 Van der Pol transitions (1000 episodes of 100
//!   periods of 0.5 s, the state measured) with the states and 48 thin-plate splines (50
//!   observables): k-means++ placement, lifting and both regressions. `fit_1e5/degree3` the
//!   same data with the 9 monomials up to degree 3; `fit_1e5/tps48_given_centres` the
//!   thin-plate fit on centres placed beforehand (no k-means: lifting and regressions).
//! - `plan/delay`: the first `plan` of `specs/van_der_pol.stl` (horizon 16) with the
//!   output-only predictor of the Van der Pol case (`degree:3+delay:3` over the position:
//!   9 observables, the past filled as a plant at rest); `plan/state_space` the same plan with
//!   the linearization at the origin (2 states), the baseline of that pair.
//!
//! The machine is shared, so every figure is also reported against `baseline`, the fixed
//! floating-point workload of benches/plant.rs measured in the same run: compare ratios.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use stlc::koopman::{self, Dictionary, Quantity, Signature, Transitions};
use stlc::model::{Matrices, ModelSignals};
use stlc::mpc::{InputCost, OutputCost, Tolerance};
use stlc::plant::Plant;
use stlc::{CheckOptions, LinearModel, Measurement, Mpc, MpcSettings};

const PERIOD_S: f64 = 0.5;

/// A fixed workload for ratios: 10^5 dependent square roots and divisions (benches/plant.rs).
fn baseline() -> f64 {
    let mut x = 1.5_f64;
    for i in 0..100_000 {
        x = (x + f64::from(i)).sqrt() / 1.000_001;
    }
    x
}

fn file(p: &str) -> String {
    format!("{}/{p}", env!("CARGO_MANIFEST_DIR"))
}

fn signature(states: &[&str]) -> Signature {
    Signature {
        name: "van-der-pol".to_owned(),
        states: states.iter().map(|s| Quantity::new(*s, "1")).collect(),
        inputs: vec![Quantity::new("u", "1")],
        disturbances: Vec::new(),
        outputs: Vec::new(),
    }
}

/// `episodes` runs of `length` periods of the oscillator under forces held 3 periods, from
/// states spread over [-2, 2] x [-3, 3], recorded over `states` (x1 and x2, or the position).
fn transitions(
    plant: &Plant,
    episodes: usize,
    length: usize,
    states: &[&str],
) -> Transitions<'static> {
    let mut data = Transitions::new(signature(states).names());
    // A fixed sequence in [0, 1): spread, no generator needed.
    let mut seed = 0.5_f64;
    let mut next = || {
        seed = (seed * 9301.0 + 0.2113).fract();
        seed
    };
    for episode in 0..episodes {
        let mut x = vec![4.0 * next() - 2.0, 6.0 * next() - 3.0];
        let mut u = 0.0;
        for k in 0..length {
            if k % 3 == 0 {
                u = 4.0 * next() - 2.0;
            }
            let step = plant.step_signals(&x, &[u], &[0.0], PERIOD_S).unwrap();
            let (x0, x1) = if states.len() == 1 {
                (vec![x[0]], vec![step.x[0]])
            } else {
                (x.clone(), step.x.clone())
            };
            data.push(x0, vec![u], Vec::new(), x1, episode).unwrap();
            x = step.x;
        }
    }
    data
}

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
    // tests/control/van_der_pol.rs: 1e-4 of a J near 0, far below what the plan depends on.
    settings.cost.exact_tolerance = Tolerance(1e-4);
    settings
}

fn linearized() -> LinearModel {
    LinearModel::from_continuous(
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
    .unwrap()
}

fn benches(c: &mut Criterion) {
    c.bench_function("baseline", |b| b.iter(|| black_box(baseline())));
    let plant = Plant::load(&file("plants/van-der-pol.toml")).unwrap();

    let data = transitions(&plant, 1000, 100, &["x1", "x2"]);
    assert_eq!(data.len(), 100_000);
    let names = ["x1".to_owned(), "x2".to_owned()];
    let inputs = ["u".to_owned()];
    let mut g = c.benchmark_group("fit_1e5");
    g.sample_size(10);
    for spec in ["tps:48", "degree:3"] {
        let dictionary = Dictionary::from_spec_signals(spec, &names, &inputs).unwrap();
        let label = spec.replace(':', "");
        g.bench_function(&label, |b| {
            b.iter(|| {
                black_box(
                    koopman::fit_edmd(signature(&["x1", "x2"]), &dictionary, &data, PERIOD_S)
                        .unwrap(),
                )
            })
        });
    }
    // The radial functions on centres placed beforehand (`stlc fit --centres`, as pykoopman
    // is given them in scripts/compare-pykoopman.py): lifting and both regressions only.
    let placed = Dictionary::from_spec_signals("tps:48", &names, &inputs)
        .unwrap()
        .placed(&data.x0)
        .unwrap();
    g.bench_function("tps48_given_centres", |b| {
        b.iter(|| {
            black_box(
                koopman::fit_edmd(signature(&["x1", "x2"]), &placed, &data, PERIOD_S).unwrap(),
            )
        })
    });
    g.finish();

    let spec = stlc::check_file(file("specs/van_der_pol.stl"), &CheckOptions::default()).unwrap();
    let log = transitions(&plant, 60, 60, &["y"]);
    let dictionary =
        Dictionary::from_spec_signals("degree:3+delay:3", &["y".to_owned()], &inputs).unwrap();
    let delay = koopman::fit_edmd(signature(&["y"]), &dictionary, &log, PERIOD_S).unwrap();
    let mut g = c.benchmark_group("plan");
    g.sample_size(20);
    let k_mpc = Mpc::new(&spec, &delay, settings()).unwrap();
    let measured = Measurement::constant(vec![2.0], &[], settings().horizon);
    g.bench_function("delay", |b| {
        b.iter(|| black_box(k_mpc.clone().plan(0, &measured).unwrap()))
    });
    let l_mpc = Mpc::new(&spec, linearized(), settings()).unwrap();
    let state = Measurement::constant(vec![2.0, 0.0], &[0.0], settings().horizon);
    g.bench_function("state_space", |b| {
        b.iter(|| black_box(l_mpc.clone().plan(0, &state).unwrap()))
    });
    g.finish();
}

criterion_group!(koopman_benches, benches);
criterion_main!(koopman_benches);
