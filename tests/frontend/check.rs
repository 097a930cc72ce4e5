//! The `check` pass on valid specs: the HIR it produces.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use stlc::check::{CheckOptions, check_source};
use stlc::hir::{Bound, CmpOp, Formula, Interval};
use stlc::span::Source;

fn check(text: &str) -> stlc::hir::Spec {
    let src = Source::new("t.stl", text);
    let checked = check_source(&src, &CheckOptions::default());
    assert!(
        !checked.diagnostics.has_errors(),
        "{}",
        checked.diagnostics.render_plain(&src)
    );
    checked.spec.unwrap()
}

#[test]
fn warm_water_spec_checks() {
    let text = std::fs::read_to_string("specs/warm_water.stl").unwrap();
    let spec = check(&text);
    assert_eq!(spec.period_s, 60.0);
    assert_eq!(spec.signals.len(), 3);
    assert_eq!(spec.signals[0].unit.as_deref(), Some("kW"));
    assert_eq!(spec.signals[0].range.unwrap().hi, 26.5);
    assert_eq!(spec.params[0].value, 420.0);
    let phi1 = spec.requirement("phi1").unwrap();
    match &spec.formula(phi1.formula).kind {
        Formula::Always(iv, body) => {
            assert_eq!(
                *iv,
                Interval {
                    lo: 7,
                    hi: Bound::End
                }
            );
            let Formula::Predicate(p) = &spec.formula(*body).kind else {
                panic!("not a predicate")
            };
            assert_eq!(p.op, CmpOp::Ge);
            assert_eq!(p.expr.constant, -40.0);
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn units_are_converted_to_the_signal_unit() {
    let spec = check(
        "period 1 min; input u : kW in [0, 10]; spec s = always[0 s, 2 min] (u + 500 W <= 3);",
    );
    let s = spec.requirement("s").unwrap();
    let Formula::Always(iv, body) = &spec.formula(s.formula).kind else {
        panic!()
    };
    assert_eq!(iv.hi, Bound::Samples(2));
    let Formula::Predicate(p) = &spec.formula(*body).kind else {
        panic!()
    };
    assert_eq!(p.expr.terms.len(), 1);
    assert!((p.expr.terms[0].1 - 1.0).abs() < 1e-12);
    assert!((p.expr.constant - (0.5 - 3.0)).abs() < 1e-12);
}

#[test]
fn param_overrides_apply_in_the_declared_unit() {
    let src = Source::new(
        "t.stl",
        "period 60 s; output y : degC; param t = 7 min; spec s = always[t, end] (y > 1);",
    );
    let opts = CheckOptions {
        params: vec![("t".to_owned(), 10.0)],
        ..CheckOptions::default()
    };
    let spec = check_source(&src, &opts).spec.unwrap();
    assert_eq!(spec.params[0].value, 10.0);
    assert!(spec.params[0].overridden);
    let Formula::Always(iv, _) = &spec.formula(spec.requirements[0].formula).kind else {
        panic!()
    };
    assert_eq!(iv.lo, 10);
}

#[test]
fn requirements_keep_source_order_despite_forward_references() {
    let spec =
        check("period 60 s; output y : degC; spec b = later; spec a = y > 1; let later = y < 90;");
    let names: Vec<&str> = spec.requirements.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["b", "a"]);
}

#[test]
fn shipped_specs_check_without_errors() {
    // Every `.stl` under specs/, subdirectories (specs/stlpy/) included.
    let mut paths = Vec::new();
    let mut dirs = vec![std::path::PathBuf::from("specs")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "stl") {
                paths.push(path);
            }
        }
    }
    assert!(paths.len() >= 9, "{paths:?}");
    paths.push("docs/tour.stl".into());
    for path in paths {
        let text = std::fs::read_to_string(&path).unwrap();
        let spec = check(&text);
        assert!(!spec.requirements.is_empty(), "{}", path.display());
    }
}
