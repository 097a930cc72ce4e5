//! Encoder cases computed by hand: sizes of the warm-water encodings, folding of known
//! samples, beyond-horizon policies, big-M diagnostics, the dense predictor source.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::compile_support::{SpecBuilder, interval, warm_water};
use nalgebra::{DMatrix, DVector};
use stlc::hir::{CmpOp, Formula, Role};
use stlc::ir::{LowerOptions, lower};
use stlc::milp::{
    BeyondHorizon, EncodeError, EncodeOptions, Encoding, FreeColumns, History, LinExpr, MilpModel,
    Origin, RobustGoal, SolveOptions, SolveStatus, encode, solve,
};
use stlc::model::{LinearModel, Matrices, ModelSignals, Quantity};
use stlc::mpc::{DensePredictor, PredictorRow, SignalPlan, StepSource, add_input_columns};

fn boolean() -> EncodeOptions {
    EncodeOptions::default()
}

fn robust() -> EncodeOptions {
    EncodeOptions {
        encoding: Encoding::Robust(RobustGoal::Maximize),
        ..EncodeOptions::default()
    }
}

#[test]
fn warm_water_boolean_sizes() {
    let (spec, _, _) = warm_water();
    let program = lower(&spec, &LowerOptions { end: 10 }).unwrap();
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 0, 10, History::new());
    let enc = encode(&program, &source, &mut model, &boolean()).unwrap();
    let phi1 = &enc.requirements[0];
    let phi2 = &enc.requirements[1];
    assert_eq!(
        (phi1.name.as_str(), phi1.binaries, phi1.rows),
        ("phi1", 0, 4)
    );
    // One binary per sample; `u <= 26.5` is implied by the range and costs no row.
    assert_eq!((phi2.binaries, phi2.rows), (11, 33));
    let sol = solve(&model, &SolveOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Optimal);
    let values = sol.values.unwrap();
    for k in 0..=10 {
        let u = values[model.var_by_name(&format!("u_{k}")).unwrap().index()];
        assert!(
            (0.001..0.01).contains(&u) || (21.2..=26.5 + 1e-9).contains(&u),
            "u_{k} = {u}"
        );
    }
}

#[test]
fn warm_water_robust_optimum() {
    let (spec, _, _) = warm_water();
    let program = lower(&spec, &LowerOptions { end: 10 }).unwrap();
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 0, 10, History::new());
    let enc = encode(&program, &source, &mut model, &robust()).unwrap();
    let sol = solve(&model, &SolveOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Optimal);
    // phi2's best is `on` with u = 23.85 (margin 2.65); phi1 can reach 60: min is 2.65.
    let rho = sol.value(enc.rho.unwrap()).unwrap();
    assert!((rho - 2.65).abs() < 1e-6, "rho = {rho}");
    // Largest M: `0.01 - u - rho` over u in [0, 26.5], rho <= 2.65 (the bound of phi2: its
    // `on` band `21.2 <= u <= 26.5` has robustness at most half its width).
    assert!((enc.big_m.unwrap().max - 29.14).abs() < 1e-9);
}

#[test]
fn known_history_folds_without_rows() {
    let (spec, u, y) = warm_water();
    let program = lower(&spec, &LowerOptions { end: 10 }).unwrap();
    let mut history = History::new();
    history.set(u, vec![22.0; 11]);
    history.set(y, vec![45.0; 11]);
    let mut model = MilpModel::new();
    let enc = encode(&program, &history, &mut model, &boolean()).unwrap();
    assert_eq!((model.num_rows(), model.num_vars()), (0, 0));
    assert!(enc.requirements.iter().all(|r| r.rows == 0));
    // A violated known sample is an infeasible row that names it.
    history.set(
        y,
        vec![
            45.0, 45.0, 45.0, 45.0, 45.0, 45.0, 45.0, 45.0, 39.0, 45.0, 45.0,
        ],
    );
    let mut model = MilpModel::new();
    encode(&program, &history, &mut model, &boolean()).unwrap();
    assert_eq!(model.num_rows(), 1);
    assert_eq!(model.rows()[0].name, "phi1.always1.t0.false");
    let sol = solve(&model, &SolveOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Infeasible);
}

#[test]
fn receding_horizon_mixes_history_columns_and_beyond() {
    let (spec, u, y) = warm_water();
    let program = lower(&spec, &LowerOptions { end: 20 }).unwrap();
    let mut history = History::new();
    history.set(u, vec![22.0; 5]);
    history.set(y, vec![30.0; 5]);
    let mut model = MilpModel::new();
    // Samples 5..=9 are columns, 10..=20 beyond the horizon.
    let source = FreeColumns::new(&mut model, &program, 5, 9, history.clone());
    let enc = encode(&program, &source, &mut model, &boolean()).unwrap();
    assert_eq!(enc.requirements[0].rows, 3); // y_7, y_8, y_9
    assert_eq!(enc.requirements[1].binaries, 5);
    // Strict: the beyond-horizon samples of phi1 and phi2 are false.
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 5, 9, history);
    let strict = EncodeOptions {
        beyond: BeyondHorizon::Strict,
        ..boolean()
    };
    encode(&program, &source, &mut model, &strict).unwrap();
    let sol = solve(&model, &SolveOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Infeasible);
}

#[test]
fn unbounded_signal_is_a_diagnostic() {
    let mut b = SpecBuilder::new(1.0);
    let x = b.signal("speed", Role::Output, None);
    let p = b.pred(&[(x, 1.0)], -3.0, CmpOp::Lt);
    let ev = b.push(Formula::Eventually(interval(0, Some(3)), p));
    b.require("p", ev);
    let program = lower(&b.spec, &LowerOptions { end: 5 }).unwrap();
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 0, 5, History::new());
    let err = encode(&program, &source, &mut model, &boolean()).unwrap_err();
    let EncodeError::UnboundedSignal(e) = err else {
        panic!("{err:?}")
    };
    assert_eq!(
        (e.signal.as_str(), e.column.as_str(), e.role),
        ("speed", "speed_0", "output")
    );
    // `always` over it needs no big-M: fine without a range.
    let mut b = SpecBuilder::new(1.0);
    let x = b.signal("speed", Role::Output, None);
    let p = b.pred(&[(x, 1.0)], -3.0, CmpOp::Lt);
    let al = b.push(Formula::Always(interval(0, Some(3)), p));
    b.require("p", al);
    let program = lower(&b.spec, &LowerOptions { end: 5 }).unwrap();
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 0, 5, History::new());
    encode(&program, &source, &mut model, &boolean()).unwrap();
}

#[test]
fn eventually_shares_predicate_literals() {
    // always[0, 4] eventually[0, 2] (x >= 1): one binary per sample of x (0..=6), not per
    // (window, sample) pair.
    let mut b = SpecBuilder::new(1.0);
    let x = b.signal("x", Role::Output, Some((0.0, 2.0)));
    let p = b.pred(&[(x, 1.0)], -1.0, CmpOp::Ge);
    let ev = b.push(Formula::Eventually(interval(0, Some(2)), p));
    let al = b.push(Formula::Always(interval(0, Some(4)), ev));
    b.require("r", al);
    let program = lower(&b.spec, &LowerOptions { end: 6 }).unwrap();
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 0, 6, History::new());
    let enc = encode(&program, &source, &mut model, &boolean()).unwrap();
    assert!(enc.requirements[0].binaries <= 7, "{:?}", enc.requirements);
}

#[test]
fn always_to_end_in_eventually_takes_rows_per_sample_not_per_pair() {
    // eventually[0, 10] always[0, end] (x >= 1) at end = 30. The always at sample t is the
    // predicate at t and the always at t + 1: made latest first, each instance's own literal
    // takes the one new sample's row and a link to the next instance's literal. Binaries
    // b0..b9 (the instance at 10 is the disjunction's remainder); rows: 10..=30 under the
    // remainder (21), 9..=30 under b9, made first (22), two for each of b0..b8 (18). With a
    // row per (instance, sample), as before, it was 286.
    let mut b = SpecBuilder::new(1.0);
    let x = b.signal("x", Role::Output, Some((0.0, 2.0)));
    let p = b.pred(&[(x, 1.0)], -1.0, CmpOp::Ge);
    let al = b.push(Formula::Always(interval(0, None), p));
    let ev = b.push(Formula::Eventually(interval(0, Some(10)), al));
    b.require("settle", ev);
    let end = 30;
    let program = lower(&b.spec, &LowerOptions { end }).unwrap();
    let mut model = MilpModel::new();
    let source = FreeColumns::new(&mut model, &program, 0, end, History::new());
    let enc = encode(&program, &source, &mut model, &boolean()).unwrap();
    let settle = &enc.requirements[0];
    assert_eq!((settle.binaries, settle.rows), (10, 61), "{settle:?}");
    // The spec holds exactly when x >= 1 from some sample in 0..=10 to the end: below 1
    // until `from` and above it after, the MILP is feasible for `from` up to 10 and not for
    // 11; a dip at the last sample makes it infeasible.
    let fixed = |from: u32, dip_at_end: bool| {
        let mut m = model.clone();
        for k in 0..=end {
            let v = m.var_by_name(&format!("x_{k}")).unwrap();
            let low = k < from || (dip_at_end && k == end);
            let value = if low { 0.5 } else { 1.5 };
            m.set_bounds(v, value, value);
        }
        solve(&m, &SolveOptions::default()).unwrap().status
    };
    for from in 0..=10 {
        assert_eq!(
            fixed(from, false),
            SolveStatus::Optimal,
            "x >= 1 from {from}"
        );
    }
    assert_eq!(fixed(11, false), SolveStatus::Infeasible);
    assert_eq!(fixed(3, true), SolveStatus::Infeasible);
}

#[test]
fn dense_predictor_source_encodes_predicted_outputs() {
    // z+ = 0.9 z + 0.1 u, y = z; from z0 = 0 with u in [0, 10], eventually[1, 3] (y >= 0.5).
    let mut b = SpecBuilder::new(1.0);
    let u = b.signal("u", Role::Input, Some((0.0, 10.0)));
    let y = b.signal("y", Role::Output, None);
    let p = b.pred(&[(y, 1.0)], -0.5, CmpOp::Ge);
    let ev = b.push(Formula::Eventually(interval(1, Some(3)), p));
    b.require("r", ev);
    let program = lower(&b.spec, &LowerOptions { end: 3 }).unwrap();
    let q = |n: &str| vec![Quantity::new(n, "")];
    let linear = LinearModel::new(
        1.0,
        ModelSignals {
            inputs: q("u"),
            states: q("z"),
            outputs: q("y"),
            disturbances: vec![],
        },
        Matrices {
            a: DMatrix::from_element(1, 1, 0.9),
            b: DMatrix::from_element(1, 1, 0.1),
            e: DMatrix::zeros(1, 0),
            f: DVector::zeros(1),
            c: DMatrix::identity(1, 1),
            d: DMatrix::zeros(1, 1),
            g: DVector::zeros(1),
        },
    )
    .unwrap();
    let row = PredictorRow {
        c: DVector::from_element(1, 1.0),
        d: vec![0.0],
        g: 0.0,
    };
    let dense = DensePredictor::new(&linear, &[0], &[row], 3);
    let z0 = DVector::zeros(1);
    let mut model = MilpModel::new();
    let u_cols = add_input_columns(&mut model, "u", u, 0, 3, (0.0, 10.0), Default::default());
    let y_exprs = dense
        .expressions(&z0, std::slice::from_ref(&u_cols), &[])
        .remove(0);
    let mut plans = vec![None; program.signals.len()];
    plans[u.index()] = Some(SignalPlan::Decision {
        history: vec![],
        columns: u_cols.clone(),
    });
    plans[y.index()] = Some(SignalPlan::Predicted {
        history: vec![0.0],
        current: None,
        predicted: y_exprs.clone(),
    });
    let traj = StepSource { k: 0, plans };
    encode(&program, &traj, &mut model, &boolean()).unwrap();
    // Minimise total input: the cheapest is one input of 5 right before the sample it lifts.
    let mut cost = LinExpr::new();
    for &col in &u_cols {
        cost.add_term(col, 1.0);
    }
    model.add_objective(&cost, 1.0);
    let sol = solve(&model, &SolveOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Optimal);
    let best = 0.5 / 0.1;
    assert!(
        (sol.objective.unwrap() - best).abs() < 1e-6,
        "{:?}",
        sol.objective
    );
    let best_y = (1..=3)
        .map(|i| sol.eval(&y_exprs[i - 1]).unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(best_y >= 0.5 - 1e-6);
    // The MPC can add rows (here: caps on the inputs) and solve again.
    for (i, &col) in u_cols.iter().enumerate() {
        let cap = LinExpr::term(col, 1.0);
        model.add_le(format!("cap.{i}"), cap, 4.0, Origin::default());
    }
    let sol = solve(&model, &SolveOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Optimal);
    assert!(sol.objective.unwrap() > best);
}
