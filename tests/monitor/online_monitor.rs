//! `monitor::Online` against the offline monitor: equal at every sample on random formulas
//! (every operator, nested, past and future) and random traces, decided exactly when the
//! formula's horizon has passed, with memory that does not grow with the trace; and on the
//! hand-computed table the RTAMT cross-check agrees with.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use crate::monitor_common::formulas::{T, build, formula, trace};
use crate::monitor_common::{self, Builder};
use proptest::prelude::*;
use stlc::check::{CheckOptions, check_source};
use stlc::hir::{FormulaId, SignalId, Spec};
use stlc::monitor::{self, Decided, IffSemantics, MonitorError, MonitorOptions, Online, Trace};
use stlc::span::Source;

/// Every value an online monitor decides over `rows`, with the number of samples pushed
/// when it was decided (`rows.len() + 1` for those decided by `finish`).
fn run_online(online: &mut Online, rows: &[Vec<f64>]) -> Vec<(Decided, usize)> {
    let mut all = Vec::new();
    for (k, row) in rows.iter().enumerate() {
        for d in online.push(row).unwrap() {
            all.push((d, k + 1));
        }
    }
    for d in online.finish().unwrap() {
        all.push((d, rows.len() + 1));
    }
    all
}

/// The rows of a trace in the order of `online.signals()`.
fn rows_of(online: &Online, trace: &Trace) -> Vec<Vec<f64>> {
    (0..trace.len())
        .map(|k| {
            online
                .signals()
                .iter()
                .map(|&id| trace.signal(id).unwrap()[k])
                .collect()
        })
        .collect()
}

/// Checks one requirement of `online` (position `r`) against the offline monitor: every
/// sample decided once, in order, with the offline values, at the push its delay predicts.
fn assert_matches_offline(
    spec: &Spec,
    root: FormulaId,
    trace: &Trace,
    opts: &MonitorOptions,
    decided: &[(Decided, usize)],
    r: usize,
    delay: Option<u64>,
) -> Result<(), TestCaseError> {
    let rob = monitor::robustness_with(spec, root, trace, opts).unwrap();
    let sat = monitor::satisfaction(spec, root, trace).unwrap();
    let n = trace.len();
    let mine: Vec<&(Decided, usize)> = decided.iter().filter(|(d, _)| d.requirement == r).collect();
    prop_assert_eq!(mine.len(), n);
    for (i, (d, pushed)) in mine.iter().enumerate() {
        prop_assert_eq!(d.sample, i as u64);
        prop_assert_eq!(d.robustness, rob[i], "robustness at sample {}", i);
        prop_assert_eq!(d.satisfied, sat[i], "satisfaction at sample {}", i);
        // Decided at the push of sample i + delay, or by `finish` when that is past the end.
        let expected = match delay {
            Some(delay) if i + (delay as usize) < n => i + delay as usize + 1,
            _ => n + 1,
        };
        prop_assert_eq!(*pushed, expected, "sample {} decided late or early", i);
    }
    Ok(())
}

fn setup(t: &T, x: Vec<f64>, y: Vec<f64>) -> (Spec, FormulaId, Trace) {
    let mut b = Builder::new(1.0, &["x", "y"]);
    let root = build(&mut b, t);
    b.req("phi", root);
    let trace = Trace::new([(SignalId(0), x), (SignalId(1), y)]).unwrap();
    (b.spec, root, trace)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("STLC_LONG").map_or(600, |_| 20_000)
    ))]

    /// Short traces (length 1 included) against windows that often run past the end.
    #[test]
    fn online_equals_offline_on_short_traces(t in formula(4, 5), (x, y) in trace(9)) {
        let (spec, root, trace) = setup(&t, x, y);
        for iff in [IffSemantics::Rtamt, IffSemantics::Sound] {
            let opts = MonitorOptions { iff };
            let mut online = Online::all(&spec, &opts).unwrap();
            let rows = rows_of(&online, &trace);
            let decided = run_online(&mut online, &rows);
            assert_matches_offline(&spec, root, &trace, &opts, &decided, 0, online.delay(0))?;
            // `finish` starts a new trace: the same run again gives the same values.
            let again = run_online(&mut online, &rows);
            prop_assert_eq!(&again, &decided);
        }
    }

    /// Longer traces: many window lengths in each, and the two-stack queues flip often.
    #[test]
    fn online_equals_offline_on_longer_traces(t in formula(6, 12), (x, y) in trace(60)) {
        let (spec, root, trace) = setup(&t, x, y);
        let opts = MonitorOptions::default();
        let mut online = Online::all(&spec, &opts).unwrap();
        let rows = rows_of(&online, &trace);
        let decided = run_online(&mut online, &rows);
        assert_matches_offline(&spec, root, &trace, &opts, &decided, 0, online.delay(0))?;
    }

    /// Several requirements sharing sub-formulas (a DAG, each node run once).
    #[test]
    fn shared_subformulas_online(t in formula(3, 4), u in formula(3, 4), (x, y) in trace(20)) {
        let mut b = Builder::new(1.0, &["x", "y"]);
        let p = build(&mut b, &t);
        let q = build(&mut b, &u);
        let both = b.add(stlc::hir::Formula::And(vec![p, q]));
        let later = b.add(stlc::hir::Formula::Eventually(monitor_common::iv(1, 3), both));
        for (name, f) in [("p", p), ("both", both), ("q", q), ("later", later), ("p_again", p)] {
            b.req(name, f);
        }
        let trace = Trace::new([(SignalId(0), x), (SignalId(1), y)]).unwrap();
        let opts = MonitorOptions::default();
        let mut online = Online::new(&b.spec, &[0, 1, 2, 3, 4], &opts).unwrap();
        prop_assert_eq!(online.requirements().len(), 5);
        let rows = rows_of(&online, &trace);
        let decided = run_online(&mut online, &rows);
        for (r, f) in [p, both, q, later, p].into_iter().enumerate() {
            assert_matches_offline(&b.spec, f, &trace, &opts, &decided, r, online.delay(r))?;
        }
    }
}

/// The values a long run holds between samples stay within what the windows need (a bound
/// from the window lengths, 2 000 times shorter than the trace).
#[test]
fn memory_does_not_grow_with_the_trace() {
    let text = "period 1 s; output x;\n\
        spec a = always[0 s, 10 s] (x >= -0.9);\n\
        spec b = (x < 0.5) until[0 s, 50 s] (x < 0);\n\
        spec c = always[0 s, 100 s] (x > 0.5 -> eventually[2 s, 20 s] (x < 0));\n\
        spec d = historically[3 s, 30 s] (x <= 1) && (x > -1 since[0 s, end] x > 0.9);\n\
        spec e = (x > 0) release[5 s, 40 s] once[0 s, 7 s] (x < -0.5);\n";
    let spec = check(text);
    let mut online = Online::all(&spec, &MonitorOptions::default()).unwrap();
    let x = |k: u64| ((k as f64) * 0.013).sin() + 0.3 * ((k as f64) * 0.7).sin();
    let mut decided = Vec::new();
    let mut peak = 0;
    for k in 0..200_000u64 {
        decided.clear();
        online.push_into(&[x(k)], &mut decided).unwrap();
        peak = peak.max(online.held_values());
    }
    assert!(peak > 0);
    // Bounded by the windows: about two domains times the sum of the window lengths, plus
    // what waits between two trims (32 samples) in each of the spec's 30-odd nodes.
    assert!(
        peak < 2 * 4 * (11 + 51 + 121 + 31 + 48) + 2 * 32 * 30,
        "{peak}"
    );
}

fn check(text: &str) -> Spec {
    let src = Source::new("test.stl", text);
    let checked = check_source(&src, &CheckOptions::default());
    assert!(
        checked.spec.is_some(),
        "{}",
        checked.diagnostics.render_plain(&src)
    );
    checked.spec.unwrap()
}

/// The table of `tests/monitor_stl.rs` (every operator from `.stl` text, windows at both
/// ends of the trace), which `scripts/rtamt-crosscheck.sh` agrees with, online.
#[test]
fn every_operator_from_text_online() {
    const INF: f64 = f64::INFINITY;
    const NINF: f64 = f64::NEG_INFINITY;
    let cases: &[(&str, [f64; 5])] = &[
        ("x >= 1", [2.0, -2.0, 1.0, 4.0, -1.0]),
        ("x == 2", [-1.0, -3.0, 0.0, -3.0, -2.0]),
        ("x >= 1 <-> x <= 4", [-1.0, -7.0, -1.0, -5.0, -5.0]),
        ("always[1 s, 2 s] (x >= 1)", [-2.0, 1.0, -1.0, -1.0, INF]),
        ("eventually[1 s, 2 s] (x >= 1)", [1.0, 4.0, 4.0, -1.0, NINF]),
        ("always[0 s, end] (x >= 1)", [-2.0, -2.0, -1.0, -1.0, -1.0]),
        (
            "eventually[2 s, end] (x >= 1)",
            [4.0, 4.0, -1.0, NINF, NINF],
        ),
        (
            "(x >= 1) until[1 s, 2 s] (x <= 1)",
            [2.0, -2.0, 1.0, 1.0, NINF],
        ),
        (
            "(x >= 1) release[1 s, 2 s] (x <= 1)",
            [2.0, -1.0, 1.0, 4.0, INF],
        ),
        (
            "historically[1 s, 2 s] (x >= 1)",
            [INF, 2.0, -2.0, -2.0, 1.0],
        ),
        ("once[1 s, 2 s] (x >= 1)", [NINF, 2.0, 2.0, 1.0, 4.0]),
        (
            "(x >= 1) since[1 s, 2 s] (x <= 1)",
            [NINF, -2.0, 1.0, 1.0, -1.0],
        ),
    ];
    for (formula, expected) in cases {
        let spec = check(&format!("period 1 s;\noutput x;\nspec phi = {formula};\n"));
        let mut online = Online::all(&spec, &MonitorOptions::default()).unwrap();
        let rows: Vec<Vec<f64>> = [3.0, -1.0, 2.0, 5.0, 0.0]
            .iter()
            .map(|&v| vec![v])
            .collect();
        let got: Vec<f64> = run_online(&mut online, &rows)
            .into_iter()
            .map(|(d, _)| d.robustness)
            .collect();
        assert_eq!(&got, expected, "{formula}");
    }
}

#[test]
fn past_only_formulas_decide_at_once_and_end_windows_at_the_end() {
    let spec = check(
        "period 60 s; output y;\n\
         spec past = once[0 s, 120 s] (y >= 40);\n\
         spec whole = always[420 s, end] (y >= 40);\n",
    );
    let online = Online::all(&spec, &MonitorOptions::default()).unwrap();
    assert_eq!(online.delay(0), Some(0));
    assert_eq!(online.delay(1), None);
    assert_eq!(online.signal_names(), ["y"]);
}

#[test]
fn bad_samples_are_typed_errors_and_leave_the_monitor_usable() {
    let mut b = Builder::new(1.0, &["x", "y"]);
    let f = b.pred(&[(0, 1e300), (1, -1e300)], 0.0, stlc::hir::CmpOp::Ge);
    b.req("phi", f);
    let mut online = Online::all(&b.spec, &MonitorOptions::default()).unwrap();
    assert!(matches!(
        online.push(&[1.0]),
        Err(MonitorError::SampleWidth(_))
    ));
    assert!(matches!(
        online.push(&[f64::NAN, 1.0]),
        Err(MonitorError::NonFiniteSample(_))
    ));
    assert!(matches!(
        online.push(&[1e10, 1e10]),
        Err(MonitorError::PredicateOverflow(_))
    ));
    assert!(matches!(online.finish(), Err(MonitorError::EmptyTrace(_))));
    let decided = online.push(&[2.0, 1.0]).unwrap();
    assert_eq!(decided.len(), 1);
    assert_eq!(decided[0].sample, 0);
    let mut sink = Vec::new();
    let missing = online.push_by(|id| (id == SignalId(0)).then_some(1.0), &mut sink);
    assert!(matches!(missing, Err(MonitorError::MissingSignal(m)) if m.name == "y"));
    online.push_by(|_| Some(1.0), &mut sink).unwrap();
    assert_eq!(sink[0].sample, 1);
}
