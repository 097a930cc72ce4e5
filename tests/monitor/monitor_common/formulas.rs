//! Random formulas (every operator, nested, past and future) and random two-signal traces
//! for the property tests (`monitor_prop`, `online_monitor`).

use proptest::prelude::*;
use stlc::hir::{Bound, CmpOp, Formula, FormulaId, Interval};

use super::Builder;

/// A formula tree, flattened into a spec arena by [`build`].
#[derive(Clone, Debug)]
pub enum T {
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

pub fn build(b: &mut Builder, t: &T) -> FormulaId {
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

pub fn has_iff(t: &T) -> bool {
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

pub fn interval(max_lo: u32, max_width: u32) -> impl Strategy<Value = Interval> {
    (0..=max_lo, prop::option::weighted(0.8, 0..=max_width)).prop_map(|(lo, w)| Interval {
        lo,
        hi: w.map_or(Bound::End, |w| Bound::Samples(lo + w)),
    })
}

pub fn cmp_op() -> impl Strategy<Value = CmpOp> {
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
pub fn leaf() -> impl Strategy<Value = T> {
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

pub fn formula(max_lo: u32, max_width: u32) -> impl Strategy<Value = T> {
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

pub fn trace(max_len: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (1..=max_len).prop_flat_map(|n| {
        let v = || prop::collection::vec((-4i32..=4).prop_map(f64::from), n);
        (v(), v())
    })
}
