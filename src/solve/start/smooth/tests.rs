//! Tests of the smooth robustness tape: its hard value against the monitor, its gradient
//! against finite differences, and the ascent within the input box.

use super::*;
use crate::milp::SampleValue;
use crate::monitor::Trace;
use crate::solve::{Problem, SolveSettings, compile};
use crate::{CheckOptions, LinearModel};

/// Shipped scenario `name` at horizon `t`, compiled, with its input columns.
fn problem(name: &str, x0: &[f64], t: usize) -> (Spec, Problem, Vec<VarId>) {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let opts = CheckOptions {
        params: vec![("T".to_owned(), t as f64)],
        ..CheckOptions::default()
    };
    let spec = crate::check_file(root.join(format!("specs/stlpy/{name}.stl")), &opts).unwrap();
    let model = LinearModel::load(root.join("models/double_integrator.toml")).unwrap();
    let settings = SolveSettings {
        horizon: t,
        ..SolveSettings::default()
    };
    let p = compile(&spec, model, x0, &settings).unwrap();
    let inputs = p
        .open_loop
        .input_columns()
        .iter()
        .flatten()
        .copied()
        .collect();
    (spec, p, inputs)
}

/// A deterministic input sequence that wanders over the box (no two samples alike).
fn wandering(bounds: &[(f64, f64)], phase: f64) -> Vec<f64> {
    bounds
        .iter()
        .enumerate()
        .map(|(j, &(lo, hi))| {
            let s = (0.37 * j as f64 + phase).sin();
            lo + 0.5 * (hi - lo) * (1.0 + s)
        })
        .collect()
}

/// The tape of `problem`'s spec over its input-only source, and the inputs' bounds.
fn tape(
    spec: &Spec,
    p: &Problem,
    inputs: &[VarId],
    conjuncts: Conjuncts,
) -> (Tape, Vec<(f64, f64)>) {
    let source = p.mpc.input_source(&p.open_loop);
    let model = p.open_loop.model();
    let samples = p.mpc.settings().horizon + 1;
    let tape = Tape::new(spec, &source, inputs, model.num_vars(), samples, conjuncts).unwrap();
    let bounds = inputs
        .iter()
        .map(|&v| model.var(v).map(|v| (v.lo, v.hi)).unwrap())
        .collect();
    (tape, bounds)
}

/// At `k = inf` the tape of the requirements alone is the monitor's robustness of the
/// trajectory the inputs drive (the dense prediction evaluated at them): every operator
/// the shipped scenarios use, `until` (DoorPuzzle) included, on inputs that satisfy and
/// violate the specs.
#[test]
fn hard_value_is_the_monitor_robustness() {
    let cases: [(&str, &[f64], usize); 5] = [
        ("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 12),
        ("either_or", &[2.0, 2.0, 0.0, 0.0], 12),
        ("door_puzzle", &[6.0, 1.0, 0.0, 0.0], 14),
        ("stepping_stones", &[2.0, 1.3, 0.0, 0.0], 8),
        ("narrow_passage", &[3.0, 3.6, 0.0, 0.0], 10),
    ];
    for (name, x0, t) in cases {
        let (spec, p, inputs) = problem(name, x0, t);
        let source = p.mpc.input_source(&p.open_loop);
        let model = p.open_loop.model();
        let tape = Tape::new(
            &spec,
            &source,
            &inputs,
            model.num_vars(),
            t + 1,
            Conjuncts::SpecOnly,
        )
        .unwrap();
        let bounds: Vec<(f64, f64)> = inputs
            .iter()
            .map(|&v| model.var(v).map(|v| (v.lo, v.hi)).unwrap())
            .collect();
        for phase in [0.0, 1.0, 2.5] {
            let u = wandering(&bounds, phase);
            let mut columns = vec![0.0; model.num_vars()];
            for (&v, &x) in inputs.iter().zip(&u) {
                columns[v.index()] = x;
            }
            let signals = (0..spec.signals.len()).map(|i| {
                let id = SignalId(i as u32);
                let mut values: Vec<f64> = Vec::new();
                for j in 0..=t as u32 {
                    let v = match source.sample(id, j) {
                        SampleValue::Known(v) => v,
                        SampleValue::Affine(e) => e.eval(&columns).unwrap(),
                        _ => *values.last().unwrap(),
                    };
                    values.push(v);
                }
                (id, values)
            });
            let trace = Trace::with_len(t + 1, signals).unwrap();
            let monitor = crate::monitor::evaluate(&spec, &trace)
                .unwrap()
                .iter()
                .map(|v| v.robustness)
                .fold(f64::INFINITY, f64::min);
            let smooth = robustness(&tape, &u);
            assert!(
                (smooth - monitor).abs() < 1e-9,
                "{name}, phase {phase}: tape {smooth}, monitor {monitor}"
            );
        }
    }
}

/// The reverse-mode gradient matches central differences at a finite sharpness.
#[test]
fn gradient_matches_finite_differences() {
    let (spec, p, inputs) = problem("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 10);
    let (tape, bounds) = tape(&spec, &p, &inputs, Conjuncts::WithRanges);
    let u = wandering(&bounds, 0.3);
    let k = 3.0;
    let (mut values, mut adjoint) = (Vec::new(), Vec::new());
    let mut grad = vec![0.0; u.len()];
    tape.forward(&u, k, &mut values);
    tape.backward(&values, k, &mut adjoint, &mut grad);
    assert!(
        grad.iter().any(|g| g.abs() > 1e-3),
        "a non-trivial gradient"
    );
    let h = 1e-6;
    for j in 0..u.len() {
        let (mut up, mut down) = (u.clone(), u.clone());
        up[j] += h;
        down[j] -= h;
        let numeric =
            (tape.forward(&up, k, &mut values) - tape.forward(&down, k, &mut values)) / (2.0 * h);
        assert!(
            (numeric - grad[j]).abs() < 1e-5 * (1.0 + numeric.abs()),
            "input {j}: analytic {}, numeric {numeric}",
            grad[j]
        );
    }
}

/// The ascent stays in the input box and ends no worse than where it started.
#[test]
fn ascent_stays_in_the_box_and_improves() {
    let (spec, p, inputs) = problem("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 20);
    let (tape, bounds) = tape(&spec, &p, &inputs, Conjuncts::WithRanges);
    let centre: Vec<f64> = bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect();
    let far = std::time::Instant::now() + std::time::Duration::from_secs(3600);
    let a = super::super::ascent::ascend(&tape, &bounds, far);
    assert!(
        a.u.iter()
            .zip(&bounds)
            .all(|(x, (lo, hi))| lo <= x && x <= hi)
    );
    assert!(a.robustness >= robustness(&tape, &centre));
    // ReachAvoid is easy for it: the candidate already satisfies the spec and the ranges.
    assert!(a.robustness > 0.0, "robustness {}", a.robustness);
}
