//! Property tests: the fast monitor equals the naive oracle on random formulas (every
//! operator, nested) and random traces (short ones, length 1, windows past the end).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::monitor_common::formulas::{T, build, formula, has_iff, trace};
use crate::monitor_common::{Builder, naive};
use proptest::prelude::*;
use stlc::hir::{Formula, FormulaId, SignalId};
use stlc::monitor::{self, IffSemantics, MonitorOptions, Trace};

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
