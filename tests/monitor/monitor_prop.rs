//! Property tests: the fast monitor equals the naive oracle on random formulas (every
//! operator, nested) and random traces (short ones, length 1, windows past the end).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::monitor_common::{Builder, naive};
use proptest::prelude::*;
use stlc::hir::{Bound, CmpOp, Formula, FormulaId, Interval, SignalId};
use stlc::monitor::{self, IffSemantics, MonitorOptions, Trace};

/// A formula tree, flattened into a spec arena by [`build`].
#[derive(Clone, Debug)]
enum T {
    True,
    False,
    Pred(Vec<(u32, f64)>, f64, CmpOp),
    Not(Box<T>),
    And(Vec<T>),
    Or(Vec<T>),
    Implies(Box<T>, Box<T>),
    Iff(Box<T>, Box<T>),
    Always(Interval, Box<T>),
    Eventually(Interval, Box<T>),
    Until(Interval, Box<T>, Box<T>),
    Release(Interval, Box<T>, Box<T>),
    Historically(Interval, Box<T>),
    Once(Interval, Box<T>),
    Since(Interval, Box<T>, Box<T>),
}

fn build(b: &mut Builder, t: &T) -> FormulaId {
    let kind = match t {
        T::True => Formula::True,
        T::False => Formula::False,
        T::Pred(terms, c, op) => return b.pred(terms, *c, *op),
        T::Not(a) => Formula::Not(build(b, a)),
        T::And(xs) => Formula::And(xs.iter().map(|x| build(b, x)).collect()),
        T::Or(xs) => Formula::Or(xs.iter().map(|x| build(b, x)).collect()),
        T::Implies(p, q) => Formula::Implies(build(b, p), build(b, q)),
        T::Iff(p, q) => Formula::Iff(build(b, p), build(b, q)),
        T::Always(i, a) => Formula::Always(*i, build(b, a)),
        T::Eventually(i, a) => Formula::Eventually(*i, build(b, a)),
        T::Until(i, p, q) => Formula::Until(*i, build(b, p), build(b, q)),
        T::Release(i, p, q) => Formula::Release(*i, build(b, p), build(b, q)),
        T::Historically(i, a) => Formula::Historically(*i, build(b, a)),
        T::Once(i, a) => Formula::Once(*i, build(b, a)),
        T::Since(i, p, q) => Formula::Since(*i, build(b, p), build(b, q)),
    };
    b.add(kind)
}

fn has_iff(t: &T) -> bool {
    match t {
        T::True | T::False | T::Pred(..) => false,
        T::Iff(..) => true,
        T::Not(a)
        | T::Always(_, a)
        | T::Eventually(_, a)
        | T::Historically(_, a)
        | T::Once(_, a) => has_iff(a),
        T::And(xs) | T::Or(xs) => xs.iter().any(has_iff),
        T::Implies(p, q) | T::Until(_, p, q) | T::Release(_, p, q) | T::Since(_, p, q) => {
            has_iff(p) || has_iff(q)
        }
    }
}

fn interval(max_lo: u32, max_width: u32) -> impl Strategy<Value = Interval> {
    (0..=max_lo, prop::option::weighted(0.8, 0..=max_width)).prop_map(|(lo, w)| Interval {
        lo,
        hi: w.map_or(Bound::End, |w| Bound::Samples(lo + w)),
    })
}

fn cmp_op() -> impl Strategy<Value = CmpOp> {
    prop_oneof![
        Just(CmpOp::Lt),
        Just(CmpOp::Le),
        Just(CmpOp::Gt),
        Just(CmpOp::Ge),
        Just(CmpOp::Eq)
    ]
}

/// Integer coefficients, constants and values keep the arithmetic exact, so equality
/// (the strict/non-strict boundary) happens often and results compare with `==`.
fn leaf() -> impl Strategy<Value = T> {
    prop_oneof![
        1 => Just(T::True),
        1 => Just(T::False),
        8 => (
            prop::collection::vec((0u32..2, prop_oneof![Just(-1.0), Just(1.0), Just(2.0)]), 1..=2),
            (-3i32..=3).prop_map(f64::from),
            cmp_op()
        )
            .prop_map(|(terms, c, op)| T::Pred(terms, c, op)),
    ]
}

fn formula(max_lo: u32, max_width: u32) -> impl Strategy<Value = T> {
    leaf().prop_recursive(4, 24, 3, move |inner| {
        let b = || inner.clone().prop_map(Box::new);
        let i = move || interval(max_lo, max_width);
        prop_oneof![
            b().prop_map(T::Not),
            prop::collection::vec(inner.clone(), 2..=3).prop_map(T::And),
            prop::collection::vec(inner.clone(), 2..=3).prop_map(T::Or),
            (b(), b()).prop_map(|(p, q)| T::Implies(p, q)),
            (b(), b()).prop_map(|(p, q)| T::Iff(p, q)),
            (i(), b()).prop_map(|(i, a)| T::Always(i, a)),
            (i(), b()).prop_map(|(i, a)| T::Eventually(i, a)),
            (i(), b(), b()).prop_map(|(i, p, q)| T::Until(i, p, q)),
            (i(), b(), b()).prop_map(|(i, p, q)| T::Release(i, p, q)),
            (i(), b()).prop_map(|(i, a)| T::Historically(i, a)),
            (i(), b()).prop_map(|(i, a)| T::Once(i, a)),
            (i(), b(), b()).prop_map(|(i, p, q)| T::Since(i, p, q)),
        ]
    })
}

fn trace(max_len: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (1..=max_len).prop_flat_map(|n| {
        let v = || prop::collection::vec((-4i32..=4).prop_map(f64::from), n);
        (v(), v())
    })
}

fn setup(t: &T, x: Vec<f64>, y: Vec<f64>) -> (stlc::hir::Spec, FormulaId, Trace) {
    let mut b = Builder::new(1.0, &["x", "y"]);
    let root = build(&mut b, t);
    let trace = Trace::new([(SignalId(0), x), (SignalId(1), y)]).unwrap();
    (b.spec, root, trace)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("STLC_LONG").map_or(600, |_| 20_000)
    ))]

    /// Short traces (length 1 included) against windows that often run past the end.
    #[test]
    fn fast_equals_naive_on_short_traces(t in formula(4, 5), (x, y) in trace(9)) {
        let (spec, root, trace) = setup(&t, x, y);
        for iff in [IffSemantics::Rtamt, IffSemantics::Sound] {
            let fast = monitor::robustness_with(&spec, root, &trace, &MonitorOptions { iff }).unwrap();
            prop_assert_eq!(fast, naive::rob_all(&spec, root, &trace, iff));
        }
        let fast = monitor::satisfaction(&spec, root, &trace).unwrap();
        prop_assert_eq!(fast, naive::sat_all(&spec, root, &trace));
    }

    /// Longer traces, so that the block algorithms see many blocks and partial last blocks.
    #[test]
    fn fast_equals_naive_on_longer_traces(t in formula(6, 12), (x, y) in trace(40)) {
        let (spec, root, trace) = setup(&t, x, y);
        let fast = monitor::robustness(&spec, root, &trace).unwrap();
        prop_assert_eq!(fast, naive::rob_all(&spec, root, &trace, IffSemantics::Rtamt));
        let fast = monitor::satisfaction(&spec, root, &trace).unwrap();
        prop_assert_eq!(fast, naive::sat_all(&spec, root, &trace));
    }

    /// Satisfaction agrees with the sign of robustness wherever that is non-zero (for `<->`
    /// only with the sound scoring).
    #[test]
    fn sign_of_robustness_agrees_with_satisfaction(t in formula(4, 5), (x, y) in trace(9)) {
        let (spec, root, trace) = setup(&t, x, y);
        let iff = if has_iff(&t) { IffSemantics::Sound } else { IffSemantics::Rtamt };
        let rob = monitor::robustness_with(&spec, root, &trace, &MonitorOptions { iff }).unwrap();
        let sat = monitor::satisfaction(&spec, root, &trace).unwrap();
        for (k, (r, s)) in rob.iter().zip(&sat).enumerate() {
            if *r > 0.0 { prop_assert!(*s, "sample {k}: robustness {r} > 0 but violated"); }
            if *r < 0.0 { prop_assert!(!*s, "sample {k}: robustness {r} < 0 but satisfied"); }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("STLC_LONG").map_or(200, |_| 5_000)
    ))]

    /// Requirements sharing sub-formulas (a DAG, evaluated once per node) give the same
    /// results as each evaluated alone.
    #[test]
    fn shared_subformulas_are_evaluated_correctly(t in formula(3, 4), (x, y) in trace(9)) {
        let mut b = Builder::new(1.0, &["x", "y"]);
        let root = build(&mut b, &t);
        let first = FormulaId(0);
        let shared = b.add(Formula::Or(vec![root, first]));
        let twice = b.add(Formula::And(vec![shared, root, shared]));
        b.req("root", root);
        b.req("shared", shared);
        b.req("twice", twice);
        b.req("root_again", root);
        let trace = Trace::new([(SignalId(0), x), (SignalId(1), y)]).unwrap();
        let all = monitor::evaluate_full(&b.spec, &[0, 1, 2, 3], &trace, &MonitorOptions::default()).unwrap();
        for (verdict, f) in all.iter().zip([root, shared, twice, root]) {
            prop_assert_eq!(&verdict.robustness, &naive::rob_all(&b.spec, f, &trace, IffSemantics::Rtamt));
            prop_assert_eq!(&verdict.satisfied, &naive::sat_all(&b.spec, f, &trace));
        }
        let v = monitor::evaluate(&b.spec, &trace).unwrap();
        prop_assert_eq!(v.len(), 4);
        prop_assert_eq!(v[2].robustness, all[2].robustness[0]);
    }
}
