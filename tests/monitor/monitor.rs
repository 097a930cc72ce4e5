//! Hand-computed robustness and satisfaction for every operator, at window edges and at the
//! end of the trace, plus the monitor's typed errors.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::monitor_common::{Builder, INF, NINF, iv, iv_end};
use stlc::hir::{CmpOp, Formula, FormulaId, SignalId};
use stlc::monitor::{self, IffSemantics, MonitorError, MonitorOptions, Trace};

/// The trace every hand computation below uses: `x = [3, -1, 2, 5, 0]`, so that
/// `p = x >= 1` has robustness `[2, -2, 1, 4, -1]` and `q = x <= 1` has `[-2, 2, -1, -4, 1]`.
const X: [f64; 5] = [3.0, -1.0, 2.0, 5.0, 0.0];

struct Fixture {
    b: Builder,
    p: FormulaId,
    q: FormulaId,
}

fn fixture() -> Fixture {
    let mut b = Builder::new(1.0, &["x"]);
    let p = b.cmp(0, CmpOp::Ge, 1.0);
    let q = b.cmp(0, CmpOp::Le, 1.0);
    Fixture { b, p, q }
}

fn trace(x: &[f64]) -> Trace {
    Trace::new([(SignalId(0), x.to_vec())]).unwrap()
}

fn rob(b: &Builder, f: FormulaId) -> Vec<f64> {
    monitor::robustness(&b.spec, f, &trace(&X)).unwrap()
}

fn sat(b: &Builder, f: FormulaId) -> Vec<bool> {
    monitor::satisfaction(&b.spec, f, &trace(&X)).unwrap()
}

const T: bool = true;
const F: bool = false;

#[test]
fn predicates_and_equality_boundary() {
    let Fixture { mut b, p, q } = fixture();
    assert_eq!(rob(&b, p), [2.0, -2.0, 1.0, 4.0, -1.0]);
    assert_eq!(sat(&b, p), [T, F, T, T, F]);
    assert_eq!(rob(&b, q), [-2.0, 2.0, -1.0, -4.0, 1.0]);
    // At x = 2 (sample 2) the robustness of all four is 0; only the non-strict ones hold.
    let ge = b.cmp(0, CmpOp::Ge, 2.0);
    let gt = b.cmp(0, CmpOp::Gt, 2.0);
    let le = b.cmp(0, CmpOp::Le, 2.0);
    let lt = b.cmp(0, CmpOp::Lt, 2.0);
    let eq = b.cmp(0, CmpOp::Eq, 2.0);
    for f in [ge, gt] {
        assert_eq!(rob(&b, f), [1.0, -3.0, 0.0, 3.0, -2.0]);
    }
    for f in [le, lt] {
        assert_eq!(rob(&b, f), [-1.0, 3.0, 0.0, -3.0, 2.0]);
    }
    assert_eq!(sat(&b, ge), [T, F, T, T, F]);
    assert_eq!(sat(&b, gt), [T, F, F, T, F]);
    assert_eq!(sat(&b, le), [F, T, T, F, T]);
    assert_eq!(sat(&b, lt), [F, T, F, F, T]);
    assert_eq!(rob(&b, eq), [-1.0, -3.0, 0.0, -3.0, -2.0]);
    assert_eq!(sat(&b, eq), [F, F, T, F, F]);
}

#[test]
fn affine_predicate_over_two_signals() {
    let mut b = Builder::new(1.0, &["x", "y"]);
    // 2 x - y + 1 >= 0
    let f = b.pred(&[(0, 2.0), (1, -1.0)], 1.0, CmpOp::Ge);
    let t = Trace::new([(SignalId(0), vec![1.0, 0.0]), (SignalId(1), vec![5.0, 1.0])]).unwrap();
    assert_eq!(monitor::robustness(&b.spec, f, &t).unwrap(), [-2.0, 0.0]);
}

#[test]
fn constants() {
    let mut b = Builder::new(1.0, &["x"]);
    let t = b.add(Formula::True);
    let f = b.add(Formula::False);
    assert_eq!(rob(&b, t), [INF; 5]);
    assert_eq!(rob(&b, f), [NINF; 5]);
    assert_eq!(sat(&b, t), [T; 5]);
    assert_eq!(sat(&b, f), [F; 5]);
}

#[test]
fn boolean_connectives() {
    let Fixture { mut b, p, q } = fixture();
    let le4 = b.cmp(0, CmpOp::Le, 4.0); // [1, 5, 2, -1, 4]
    let not = b.add(Formula::Not(p));
    let and = b.add(Formula::And(vec![p, le4]));
    let and3 = b.add(Formula::And(vec![p, le4, q]));
    let or = b.add(Formula::Or(vec![p, le4]));
    let implies = b.add(Formula::Implies(p, le4));
    assert_eq!(rob(&b, not), [-2.0, 2.0, -1.0, -4.0, 1.0]);
    assert_eq!(rob(&b, and), [1.0, -2.0, 1.0, -1.0, -1.0]);
    assert_eq!(rob(&b, and3), [-2.0, -2.0, -1.0, -4.0, -1.0]);
    assert_eq!(rob(&b, or), [2.0, 5.0, 2.0, 4.0, 4.0]);
    assert_eq!(rob(&b, implies), [1.0, 5.0, 2.0, -1.0, 4.0]);
    assert_eq!(sat(&b, implies), [T, T, T, F, T]);
}

#[test]
fn iff_rtamt_and_sound() {
    let Fixture { mut b, p, .. } = fixture();
    let le4 = b.cmp(0, CmpOp::Le, 4.0); // [1, 5, 2, -1, 4]
    let iff = b.add(Formula::Iff(p, le4));
    // RTAMT: -|p - q|, never positive: sample 0 holds (both true) with robustness -1.
    assert_eq!(rob(&b, iff), [-1.0, -7.0, -1.0, -5.0, -5.0]);
    assert_eq!(sat(&b, iff), [T, F, T, F, F]);
    let sound = MonitorOptions {
        iff: IffSemantics::Sound,
    };
    let r = monitor::robustness_with(&b.spec, iff, &trace(&X), &sound).unwrap();
    assert_eq!(r, [1.0, -2.0, 1.0, -1.0, -1.0]);
    // Infinite operands: RTAMT's formula would give NaN for inf - inf.
    let t = b.add(Formula::True);
    let tt = b.add(Formula::Iff(t, t));
    assert_eq!(rob(&b, tt), [0.0; 5]);
}

#[test]
fn always_and_eventually_with_truncated_and_empty_windows() {
    let Fixture { mut b, p, .. } = fixture();
    let al = b.add(Formula::Always(iv(1, 2), p));
    let ev = b.add(Formula::Eventually(iv(1, 2), p));
    let point = b.add(Formula::Always(iv(0, 0), p));
    let al_end = b.add(Formula::Always(iv_end(0), p));
    let ev_end = b.add(Formula::Eventually(iv_end(2), p));
    let wide = b.add(Formula::Always(iv(0, 1000), p));
    // Sample 3's window [4, 5] is cut at 4; sample 4's [5, 6] is empty.
    assert_eq!(rob(&b, al), [-2.0, 1.0, -1.0, -1.0, INF]);
    assert_eq!(rob(&b, ev), [1.0, 4.0, 4.0, -1.0, NINF]);
    assert_eq!(sat(&b, al), [F, T, F, F, T]);
    assert_eq!(sat(&b, ev), [T, T, T, F, F]);
    assert_eq!(rob(&b, point), rob(&b, p));
    assert_eq!(rob(&b, al_end), [-2.0, -2.0, -1.0, -1.0, -1.0]);
    assert_eq!(rob(&b, ev_end), [4.0, 4.0, -1.0, NINF, NINF]);
    assert_eq!(rob(&b, wide), rob(&b, al_end));
}

#[test]
fn until_inner_range_starts_at_the_evaluation_sample() {
    let Fixture { mut b, p, q } = fixture();
    let u0 = b.add(Formula::Until(iv(0, 2), p, q));
    let u1 = b.add(Formula::Until(iv(1, 2), p, q));
    let u_end = b.add(Formula::Until(iv_end(0), p, q));
    assert_eq!(rob(&b, u0), [2.0, 2.0, 1.0, 1.0, 1.0]);
    // At 1, p must hold on [1, t-1] even though t >= 2: p(1) = -2 caps everything.
    assert_eq!(rob(&b, u1), [2.0, -2.0, 1.0, 1.0, NINF]);
    assert_eq!(sat(&b, u1), [T, F, T, T, F]);
    assert_eq!(rob(&b, u_end), [2.0, 2.0, 1.0, 1.0, 1.0]);
}

#[test]
fn release_is_the_dual_of_until() {
    let Fixture { mut b, p, q } = fixture();
    let r = b.add(Formula::Release(iv(1, 2), p, q));
    assert_eq!(rob(&b, r), [2.0, -1.0, 1.0, 4.0, INF]);
    assert_eq!(sat(&b, r), [T, F, T, T, T]);
}

#[test]
fn past_operators_mirror_at_sample_zero() {
    let Fixture { mut b, p, q } = fixture();
    let h = b.add(Formula::Historically(iv(1, 2), p));
    let o = b.add(Formula::Once(iv(1, 2), p));
    let h_end = b.add(Formula::Historically(iv_end(0), p));
    let o_end = b.add(Formula::Once(iv_end(2), p));
    let s12 = b.add(Formula::Since(iv(1, 2), p, q));
    let s01 = b.add(Formula::Since(iv(0, 1), p, q));
    assert_eq!(rob(&b, h), [INF, 2.0, -2.0, -2.0, 1.0]);
    assert_eq!(rob(&b, o), [NINF, 2.0, 2.0, 1.0, 4.0]);
    assert_eq!(rob(&b, h_end), [2.0, -2.0, -2.0, -2.0, -2.0]);
    assert_eq!(rob(&b, o_end), [NINF, NINF, 2.0, 2.0, 2.0]);
    assert_eq!(rob(&b, s12), [NINF, -2.0, 1.0, 1.0, -1.0]);
    assert_eq!(rob(&b, s01), [-2.0, 2.0, 1.0, -1.0, 1.0]);
    assert_eq!(sat(&b, s01), [F, T, T, F, T]);
}

#[test]
fn a_trace_of_one_sample() {
    let Fixture { mut b, p, q } = fixture();
    let al = b.add(Formula::Always(iv(1, 2), p));
    let ev = b.add(Formula::Eventually(iv(0, 2), p));
    let u = b.add(Formula::Until(iv(1, 3), p, q));
    let h = b.add(Formula::Historically(iv(1, 1), p));
    let s = b.add(Formula::Since(iv(0, 3), p, q));
    let t = trace(&[3.0]);
    let r = |f| monitor::robustness(&b.spec, f, &t).unwrap();
    assert_eq!(r(al), [INF]);
    assert_eq!(r(ev), [2.0]);
    assert_eq!(r(u), [NINF]);
    assert_eq!(r(h), [INF]);
    assert_eq!(r(s), [-2.0]);
}

#[test]
fn evaluate_reports_each_requirement_at_sample_zero() {
    let Fixture { mut b, p, q } = fixture();
    let al = b.add(Formula::Always(iv(1, 2), p));
    let both = b.add(Formula::And(vec![al, al]));
    let ev = b.add(Formula::Eventually(iv(0, 4), q));
    b.req("phi1", both);
    b.req("phi2", ev);
    b.req("again", al);
    let v = monitor::evaluate(&b.spec, &trace(&X)).unwrap();
    let got: Vec<_> = v
        .iter()
        .map(|v| (v.name.as_str(), v.satisfied, v.robustness))
        .collect();
    assert_eq!(
        got,
        [
            ("phi1", false, -2.0),
            ("phi2", true, 2.0),
            ("again", false, -2.0)
        ]
    );
}

#[test]
fn horizon_counts_nested_windows() {
    let Fixture { mut b, p, q } = fixture();
    let ev = b.add(Formula::Eventually(iv(0, 3), p));
    let al = b.add(Formula::Always(iv(2, 10), ev));
    let u = b.add(Formula::Until(iv_end(4), al, q));
    assert_eq!(monitor::horizon(&b.spec, al), 13);
    assert_eq!(monitor::horizon(&b.spec, u), 17);
    assert_eq!(monitor::signals_used(&b.spec, &[u]), [SignalId(0)]);
}

#[test]
fn trace_errors_are_typed() {
    let x = SignalId(0);
    let y = SignalId(1);
    assert!(matches!(
        Trace::new([(x, vec![])]),
        Err(MonitorError::EmptyTrace(_))
    ));
    assert!(matches!(
        Trace::new(Vec::new()),
        Err(MonitorError::EmptyTrace(_))
    ));
    assert!(matches!(
        Trace::new([(x, vec![1.0, 2.0]), (y, vec![1.0])]),
        Err(MonitorError::LengthMismatch(e)) if e.expected == 2 && e.found == 1
    ));
    assert!(matches!(
        Trace::new([(x, vec![1.0, f64::NAN])]),
        Err(MonitorError::NonFiniteSample(e)) if e.sample == 1
    ));
    assert!(matches!(
        Trace::new([(x, vec![f64::INFINITY])]),
        Err(MonitorError::NonFiniteSample(e)) if e.sample == 0
    ));
    assert!(matches!(
        Trace::new([(x, vec![1.0]), (x, vec![2.0])]),
        Err(MonitorError::DuplicateSignal(_))
    ));
}

#[test]
fn monitor_errors_are_typed() {
    let mut b = Builder::new(1.0, &["x", "y"]);
    let fy = b.cmp(1, CmpOp::Ge, 0.0);
    let only_x = trace(&[1.0]);
    let err = monitor::robustness(&b.spec, fy, &only_x).unwrap_err();
    assert!(matches!(&err, MonitorError::MissingSignal(e) if e.name == "y"));
    assert_eq!(err.to_string(), "the trace has no values for signal `y`");
    assert!(matches!(
        monitor::robustness(&b.spec, FormulaId(99), &only_x),
        Err(MonitorError::UnknownFormula(_))
    ));
    let huge = b.pred(&[(0, 1e300), (1, -1e300)], 0.0, CmpOp::Ge);
    let t = Trace::new([
        (SignalId(0), vec![1.0, 1e10]),
        (SignalId(1), vec![1.0, 1e10]),
    ])
    .unwrap();
    assert!(matches!(
        monitor::robustness(&b.spec, huge, &t),
        Err(MonitorError::PredicateOverflow(e)) if e.sample == 1
    ));
}
