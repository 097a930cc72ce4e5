//! Property: over random stable MIMO LTI models (2-3 inputs, 2-3 outputs, 2-3 states) and
//! random specs of the supported fragment (linear predicates on inputs and outputs, `&&`,
//! `||`, `always`, `eventually`, `until`, `once`, `historically`, nested), whenever `plan`
//! reports a feasible plan, the monitor (the reference semantics) says the predicted
//! trajectory satisfies every requirement.
//!
//! The run ends at sample `END` = Np - 1, so the plan covers every sample the spec can see:
//! inputs at `0..=END` are decision columns and outputs at `1..=END` are predicted (sample 0 is
//! measured). The monitor reads the same trajectory: the planned inputs and the predicted
//! outputs.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::panic)]

use std::cell::Cell;

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use stlc::hir::{Role, SignalId};
use stlc::model::{Matrices, ModelSignals, Quantity};
use stlc::mpc::{CostSettings, InfeasibilityPolicy, StepStatus};
use stlc::{CheckOptions, LinearModel, Measurement, Mpc, MpcSettings, Trace};

const HORIZON: usize = 5;
const END: u32 = 4;
/// HiGHS and Clarabel meet rows to their primal feasibility tolerance (1e-7 and 1e-8); a
/// predicate the plan holds exactly at its threshold may read up to this much below it.
const FEASIBILITY_TOL: f64 = 1e-6;

/// A random formula with future reach at most `budget` samples.
fn formula(inputs: usize, outputs: usize, budget: u32, depth: u32) -> BoxedStrategy<String> {
    let atom = (
        prop::bool::ANY,
        0..inputs.max(outputs),
        prop::bool::ANY,
        -15i32..=15,
    )
        .prop_map(move |(on_input, i, ge, c)| {
            let c = f64::from(c) / 10.0;
            let name = if on_input {
                format!("u{}", i % inputs)
            } else {
                format!("y{}", i % outputs)
            };
            // Twice the input's scale for outputs, which move more.
            let c = if on_input { c * 0.5 } else { c };
            format!("({name} {} {c})", if ge { ">=" } else { "<=" })
        })
        .boxed();
    if depth == 0 {
        return atom;
    }
    let sub = move |b: u32| formula(inputs, outputs, b, depth - 1);
    let window = move |b: u32| (0..=b).prop_flat_map(move |lo| (Just(lo), lo..=b));
    let mut options: Vec<BoxedStrategy<String>> = vec![
        atom,
        (sub(budget), sub(budget))
            .prop_map(|(a, b)| format!("({a} && {b})"))
            .boxed(),
        (sub(budget), sub(budget))
            .prop_map(|(a, b)| format!("({a} || {b})"))
            .boxed(),
        (window(2), sub(budget))
            .prop_map(|((lo, hi), a)| format!("once[{lo} s, {hi} s] {a}"))
            .boxed(),
        (window(2), sub(budget))
            .prop_map(|((lo, hi), a)| format!("historically[{lo} s, {hi} s] {a}"))
            .boxed(),
    ];
    if budget > 0 {
        let fut = move |kw: &'static str| {
            window(budget)
                .prop_flat_map(move |(lo, hi)| {
                    (
                        Just((lo, hi)),
                        formula(inputs, outputs, budget - hi, depth - 1),
                    )
                })
                .prop_map(move |((lo, hi), a)| format!("{kw}[{lo} s, {hi} s] {a}"))
                .boxed()
        };
        options.push(fut("always"));
        options.push(fut("eventually"));
        options.push(
            window(budget)
                .prop_flat_map(move |(lo, hi)| {
                    (
                        Just((lo, hi)),
                        formula(inputs, outputs, budget - hi, depth - 1),
                        formula(inputs, outputs, budget - hi, depth - 1),
                    )
                })
                .prop_map(|((lo, hi), a, b)| format!("({a} until[{lo} s, {hi} s] {b})"))
                .boxed(),
        );
    }
    proptest::strategy::Union::new(options).boxed()
}

#[derive(Debug, Clone)]
struct Case {
    n: usize,
    m: usize,
    q: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    x0: Vec<f64>,
    specs: Vec<String>,
}

fn case() -> impl Strategy<Value = Case> {
    (2usize..=3, 2usize..=3, 2usize..=3).prop_flat_map(|(n, m, q)| {
        (
            prop::collection::vec(-1.0f64..1.0, n * n),
            prop::collection::vec(-1.0f64..1.0, n * m),
            prop::collection::vec(-1.0f64..1.0, q * n),
            prop::collection::vec(-2.0f64..2.0, n),
            prop::collection::vec(formula(m, q, END, 2), 1..=2),
        )
            .prop_map(move |(a, b, c, x0, specs)| Case {
                n,
                m,
                q,
                a,
                b,
                c,
                x0,
                specs,
            })
    })
}

fn names(prefix: &str, k: usize) -> Vec<Quantity> {
    (0..k)
        .map(|i| Quantity::new(format!("{prefix}{i}"), ""))
        .collect()
}

/// The model of a case: `A` scaled to row-sum norm 0.9 (so stable).
fn model(case: &Case) -> LinearModel {
    let mut a = DMatrix::from_row_slice(case.n, case.n, &case.a);
    let norm = a
        .row_iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if norm > 0.9 {
        a *= 0.9 / norm;
    }
    LinearModel::new(
        1.0,
        ModelSignals {
            inputs: names("u", case.m),
            states: names("x", case.n),
            outputs: names("y", case.q),
            disturbances: vec![],
        },
        Matrices {
            a,
            b: DMatrix::from_row_slice(case.n, case.m, &case.b),
            e: DMatrix::zeros(case.n, 0),
            f: DVector::zeros(case.n),
            c: DMatrix::from_row_slice(case.q, case.n, &case.c),
            d: DMatrix::zeros(case.q, case.m),
            g: DVector::zeros(case.q),
        },
    )
    .unwrap()
}

fn spec_text(case: &Case) -> String {
    let mut text = String::from("period 1 s;\n");
    for j in 0..case.m {
        text.push_str(&format!("input u{j} in [-1, 1];\n"));
    }
    for i in 0..case.q {
        text.push_str(&format!("output y{i} in [-20, 20];\n"));
    }
    for (r, f) in case.specs.iter().enumerate() {
        text.push_str(&format!("spec r{r} = {f};\n"));
    }
    text
}

/// Plans sample 0; if the plan is feasible, returns the monitor's verdicts on it.
fn check(case: &Case) -> Result<Option<Vec<stlc::Verdict>>, TestCaseError> {
    let text = spec_text(case);
    let spec = match stlc::check_str("random.stl", &text, &CheckOptions::default()) {
        Ok(s) => s,
        Err(e) => return Err(TestCaseError::fail(format!("{:?}\n{text}", e.report()))),
    };
    let outputs: Vec<(String, f64, f64)> =
        (0..case.q).map(|i| (format!("y{i}"), 1.0, 0.0)).collect();
    let inputs: Vec<(String, f64)> = (0..case.m).map(|j| (format!("u{j}"), 0.1)).collect();
    let o: Vec<(&str, f64, f64)> = outputs
        .iter()
        .map(|(n, w, r)| (n.as_str(), *w, *r))
        .collect();
    let i: Vec<(&str, f64)> = inputs.iter().map(|(n, w)| (n.as_str(), *w)).collect();
    let settings = MpcSettings {
        horizon: HORIZON,
        end_s: Some(f64::from(END)),
        cost: CostSettings::quadratic(&o, &i),
        policy: InfeasibilityPolicy::Stop,
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(&spec, model(case), settings).unwrap();
    let d = mpc
        .plan(0, &Measurement::constant(case.x0.clone(), &[], HORIZON))
        .unwrap();
    if d.status != StepStatus::Optimal {
        return Ok(None);
    }
    let samples = END as usize + 1;
    let columns: Vec<(SignalId, Vec<f64>)> = spec
        .signals
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let values: Vec<f64> = match s.role {
                Role::Input => d.planned_inputs
                    [d.input_names.iter().position(|n| *n == s.name).unwrap()][..samples]
                    .to_vec(),
                _ => d.prediction(&s.name).unwrap()[..samples].to_vec(),
            };
            (SignalId(u32::try_from(index).unwrap()), values)
        })
        .collect();
    let trace = Trace::new(columns).unwrap();
    Ok(Some(stlc::evaluate(&spec, &trace).unwrap()))
}

#[test]
fn a_feasible_plan_satisfies_the_spec_per_the_monitor() {
    // A fixed seed unless PROPTEST_RNG_SEED asks for another, so that a landing does not
    // depend on what it draws. On random seeds about one run in fifteen met a step whose
    // Kelley loop ended 2e-6 from its 1e-6 gap after 50 rounds (branch and bound had given the
    // step to HiGHS); that step was an error then and is an incumbent now
    // (`Decision::cost_not_converged`, docs/experiments.md).
    let config = Config::default();
    let rng_seed = match config.rng_seed {
        RngSeed::Random if std::env::var_os("PROPTEST_RNG_SEED").is_none() => RngSeed::Fixed(1),
        seed => seed,
    };
    let mut runner = TestRunner::new(Config {
        cases: 200,
        rng_seed,
        ..config
    });
    let feasible = Cell::new(0usize);
    let total = Cell::new(0usize);
    runner
        .run(&case(), |case| {
            total.set(total.get() + 1);
            if let Some(verdicts) = check(&case)? {
                feasible.set(feasible.get() + 1);
                for v in verdicts {
                    prop_assert!(
                        v.robustness >= -FEASIBILITY_TOL,
                        "{}: robustness {} on the plan of\n{}",
                        v.name,
                        v.robustness,
                        spec_text(&case)
                    );
                }
            }
            Ok(())
        })
        .unwrap();
    // The property must have been exercised, not skipped.
    assert!(
        feasible.get() * 4 >= total.get(),
        "only {} of {} random problems were feasible",
        feasible.get(),
        total.get()
    );
}
