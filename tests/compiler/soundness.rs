//! Soundness of the MILP encodings against the monitor: for random formulas (every operator,
//! depth up to 4) and random traces, with every signal fixed to the trace, the boolean MILP is
//! feasible exactly when the monitor says the requirement holds, and the robust optimum equals
//! the monitor's robustness within 1e-6. Each case runs twice: with the signals as columns fixed
//! by equality rows (the rows and big-M constants are exercised) and with the signals as known
//! history (everything folds at compile time).
//!
//! `<->` is scored with `IffSemantics::Sound` (`(a -> b) && (b -> a)`), which is what a one-sided
//! encoding can express; satisfaction does not depend on it.
//!
//! Cases: 256 by default; `STLC_LONG=1` runs 10 000.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::compile_support::{SpecBuilder, interval};
use proptest::prelude::*;
use stlc::hir::{CmpOp, Formula, FormulaId, Role, SignalId};
use stlc::ir::{LowerOptions, lower};
use stlc::milp::{
    EncodeOptions, Encoding, FreeColumns, History, LinExpr, MilpModel, Origin, RobustGoal,
    SolveOptions, SolveStatus, TrajectorySource, encode, solve,
};
use stlc::monitor::{self, IffSemantics, MonitorOptions, Trace};

/// A random formula before it is put into an arena.
#[derive(Clone, Debug)]
enum F {
    True,
    False,
    /// Terms (signal, coefficient), constant in half units, operator.
    Pred(Vec<(u32, i8)>, i8, u8),
    Not(Box<F>),
    And(Vec<F>),
    Or(Vec<F>),
    Implies(Box<F>, Box<F>),
    Iff(Box<F>, Box<F>),
    /// Operator 0..4 (always, eventually, historically, once), lo, hi (None = end).
    Unary(u8, u8, Option<u8>, Box<F>),
    /// Operator 0..3 (until, release, since), lo, hi.
    Binary(u8, u8, Option<u8>, Box<F>, Box<F>),
}

const SIGNALS: u32 = 2;
/// Signal values and predicate constants are multiples of 0.5: a predicate is either exactly 0
/// or at least 0.5 away from it, far beyond the strict margin and the solver tolerances.
const GRID: f64 = 0.5;
const RANGE: f64 = 3.0;

fn window() -> impl Strategy<Value = (u8, Option<u8>)> {
    (0u8..=2, prop::option::weighted(0.8, 0u8..=2)).prop_map(|(lo, len)| (lo, len.map(|l| lo + l)))
}

fn formula() -> impl Strategy<Value = F> {
    let leaf = prop_oneof![
        1 => Just(F::True),
        1 => Just(F::False),
        8 => (
            prop::collection::vec((0..SIGNALS, prop::sample::select(vec![-2i8, -1, 1, 2])), 1..=2),
            -8i8..=8,
            0u8..5
        )
            .prop_map(|(t, c, op)| F::Pred(t, c, op)),
    ];
    leaf.prop_recursive(4, 24, 3, |inner| {
        prop_oneof![
            1 => inner.clone().prop_map(|f| F::Not(Box::new(f))),
            2 => prop::collection::vec(inner.clone(), 2..=3).prop_map(F::And),
            2 => prop::collection::vec(inner.clone(), 2..=3).prop_map(F::Or),
            1 => (inner.clone(), inner.clone()).prop_map(|(a, b)| F::Implies(Box::new(a), Box::new(b))),
            1 => (inner.clone(), inner.clone()).prop_map(|(a, b)| F::Iff(Box::new(a), Box::new(b))),
            4 => (0u8..4, window(), inner.clone())
                .prop_map(|(op, (lo, hi), f)| F::Unary(op, lo, hi, Box::new(f))),
            3 => (0u8..3, window(), inner.clone(), inner)
                .prop_map(|(op, (lo, hi), a, b)| F::Binary(op, lo, hi, Box::new(a), Box::new(b))),
        ]
    })
}

fn build(b: &mut SpecBuilder, f: &F) -> FormulaId {
    match f {
        F::True => b.push(Formula::True),
        F::False => b.push(Formula::False),
        F::Pred(terms, c, op) => {
            let mut merged: Vec<(SignalId, f64)> = Vec::new();
            for &(s, coef) in terms {
                match merged.iter_mut().find(|(t, _)| t.0 == s) {
                    Some(entry) => entry.1 += f64::from(coef),
                    None => merged.push((SignalId(s), f64::from(coef))),
                }
            }
            merged.retain(|&(_, c)| c != 0.0);
            let op = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq][usize::from(*op)];
            b.pred(&merged, f64::from(*c) * GRID, op)
        }
        F::Not(a) => {
            let a = build(b, a);
            b.push(Formula::Not(a))
        }
        F::And(fs) | F::Or(fs) => {
            let ids = fs.iter().map(|g| build(b, g)).collect();
            b.push(if matches!(f, F::And(_)) {
                Formula::And(ids)
            } else {
                Formula::Or(ids)
            })
        }
        F::Implies(x, y) | F::Iff(x, y) => {
            let (x, y) = (build(b, x), build(b, y));
            b.push(if matches!(f, F::Implies(..)) {
                Formula::Implies(x, y)
            } else {
                Formula::Iff(x, y)
            })
        }
        F::Unary(op, lo, hi, a) => {
            let a = build(b, a);
            let iv = interval(u32::from(*lo), hi.map(u32::from));
            b.push(match op {
                0 => Formula::Always(iv, a),
                1 => Formula::Eventually(iv, a),
                2 => Formula::Historically(iv, a),
                _ => Formula::Once(iv, a),
            })
        }
        F::Binary(op, lo, hi, x, y) => {
            let (x, y) = (build(b, x), build(b, y));
            let iv = interval(u32::from(*lo), hi.map(u32::from));
            b.push(match op {
                0 => Formula::Until(iv, x, y),
                1 => Formula::Release(iv, x, y),
                _ => Formula::Since(iv, x, y),
            })
        }
    }
}

fn trace() -> impl Strategy<Value = Vec<Vec<f64>>> {
    (3usize..=7).prop_flat_map(|len| {
        prop::collection::vec(
            prop::collection::vec((-6i8..=6).prop_map(|v| f64::from(v) * GRID), len),
            SIGNALS as usize,
        )
    })
}

/// How the signals reach the encoder.
#[derive(Clone, Copy, Debug)]
enum Mode {
    /// Free columns fixed by equality rows.
    Rows,
    /// Known history: everything folds.
    Folded,
}

/// Tolerances well below the 1e-6 of the comparison: with HiGHS' defaults a binary accepted at
/// `1 - 1e-7` relaxes a row with a big-M of 10 by 1e-6.
fn tight() -> SolveOptions {
    SolveOptions {
        feasibility_tolerance: Some(1e-9),
        ..SolveOptions::default()
    }
}

/// Builds and solves one encoding; returns the status and, for the robust one, `rho`.
fn run(
    program: &stlc::ir::Program,
    values: &[Vec<f64>],
    mode: Mode,
    encoding: Encoding,
) -> (SolveStatus, Option<f64>) {
    let end = u32::try_from(values[0].len() - 1).unwrap();
    let mut history = History::new();
    for (s, v) in values.iter().enumerate() {
        history.set(SignalId(s as u32), v.clone());
    }
    let mut model = MilpModel::new();
    let opts = EncodeOptions {
        encoding,
        ..EncodeOptions::default()
    };
    let enc = match mode {
        Mode::Rows => {
            let source = FreeColumns::new(&mut model, program, 0, end, History::new());
            for s in program.used_signals() {
                for k in 0..=end {
                    let var = source.column(s, k).unwrap();
                    let v = values[s.index()][k as usize];
                    model.add_row(
                        format!("fix.{}.{k}", s.0),
                        v,
                        LinExpr::term(var, 1.0),
                        v,
                        Origin::default(),
                    );
                }
            }
            encode(program, &source as &dyn TrajectorySource, &mut model, &opts).unwrap()
        }
        Mode::Folded => encode(program, &history, &mut model, &opts).unwrap(),
    };
    let sol = solve(&model, &tight()).unwrap();
    let rho = enc.rho.and_then(|r| sol.value(r));
    (sol.status, rho)
}

fn check_case(f: &F, values: &[Vec<f64>]) -> Result<(), TestCaseError> {
    let mut b = SpecBuilder::new(1.0);
    for s in 0..SIGNALS {
        b.signal(&format!("x{s}"), Role::Output, Some((-RANGE, RANGE)));
    }
    let root = build(&mut b, f);
    b.require("r", root);
    check_spec(b.spec, values)
}

/// Two requirements over shared subformulas, `f || g` and `!f || g`: the encodings of `f`'s
/// and `g`'s (subformula, sample) pairs are shared across requirements and polarities.
fn check_shared(f: &F, g: &F, values: &[Vec<f64>]) -> Result<(), TestCaseError> {
    let mut b = SpecBuilder::new(1.0);
    for s in 0..SIGNALS {
        b.signal(&format!("x{s}"), Role::Output, Some((-RANGE, RANGE)));
    }
    let f = build(&mut b, f);
    let g = build(&mut b, g);
    let first = b.push(Formula::Or(vec![f, g]));
    let not_f = b.push(Formula::Not(f));
    let second = b.push(Formula::Or(vec![not_f, g]));
    b.require("r1", first);
    b.require("r2", second);
    check_spec(b.spec, values)
}

fn check_spec(spec: stlc::hir::Spec, values: &[Vec<f64>]) -> Result<(), TestCaseError> {
    let end = u32::try_from(values[0].len() - 1).unwrap();
    let program = lower(&spec, &LowerOptions { end }).unwrap();

    let trace = Trace::new(
        values
            .iter()
            .enumerate()
            .map(|(s, v)| (SignalId(s as u32), v.clone())),
    )
    .unwrap();
    let sound = MonitorOptions {
        iff: IffSemantics::Sound,
    };
    // All requirements at sample 0: satisfied when each is, robustness the minimum.
    let mut expected_rob = f64::INFINITY;
    let mut expected_sat = true;
    for req in &spec.requirements {
        let root = req.formula;
        let rob = monitor::robustness_with(&spec, root, &trace, &sound).unwrap()[0];
        let sat = monitor::satisfaction(&spec, root, &trace).unwrap()[0];
        // The hand-written reference of the test support agrees with the monitor.
        prop_assert_eq!(
            crate::compile_support::satisfied(&spec, root, &values.to_vec(), 0),
            sat
        );
        let reference = crate::compile_support::robustness(&spec, root, &values.to_vec(), 0);
        prop_assert!(reference == rob || (reference - rob).abs() < 1e-9);
        expected_rob = expected_rob.min(rob);
        expected_sat &= sat;
    }

    for mode in [Mode::Rows, Mode::Folded] {
        let (status, _) = run(&program, values, mode, Encoding::Boolean);
        let feasible = status == SolveStatus::Optimal;
        prop_assert!(
            feasible || status == SolveStatus::Infeasible,
            "{mode:?}: status {status:?}"
        );
        prop_assert_eq!(feasible, expected_sat, "{:?}: boolean feasibility", mode);

        let (status, rho) = run(
            &program,
            values,
            mode,
            Encoding::Robust(RobustGoal::Maximize),
        );
        if expected_rob == f64::INFINITY {
            prop_assert!(
                matches!(
                    status,
                    SolveStatus::Unbounded | SolveStatus::InfeasibleOrUnbounded
                ),
                "{mode:?}: +inf robustness, status {status:?}"
            );
        } else if expected_rob == f64::NEG_INFINITY {
            prop_assert_eq!(
                status,
                SolveStatus::Infeasible,
                "{:?}: -inf robustness",
                mode
            );
        } else {
            prop_assert_eq!(status, SolveStatus::Optimal, "{:?}", mode);
            let rho = rho.unwrap();
            prop_assert!(
                (rho - expected_rob).abs() <= 1e-6,
                "{mode:?}: rho {rho} vs monitor {expected_rob}"
            );
        }
    }
    Ok(())
}

fn cases() -> u32 {
    if std::env::var_os("STLC_LONG").is_some() {
        10_000
    } else {
        256
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn milp_agrees_with_monitor(f in formula(), values in trace()) {
        check_case(&f, &values)?;
    }

    #[test]
    fn shared_subformulas_agree_with_monitor(f in formula(), g in formula(), values in trace()) {
        check_shared(&f, &g, &values)?;
    }
}
