//! The monitor on specs parsed from `.stl` text (front end + monitor): every operator on
//! the hand-computed trace of `tests/monitor.rs`, and the paper's warm-water specs.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use stlc::check::{CheckOptions, check_source};
use stlc::hir::Spec;
use stlc::monitor::{self, Trace};
use stlc::span::Source;

const INF: f64 = f64::INFINITY;
const NINF: f64 = f64::NEG_INFINITY;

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

/// Robustness of `spec phi = FORMULA;` over `x = [3, -1, 2, 5, 0]` at 1 s.
fn rob(formula: &str) -> Vec<f64> {
    let spec = check(&format!("period 1 s;\noutput x;\nspec phi = {formula};\n"));
    let x = spec.signal_by_name("x").unwrap();
    let trace = Trace::new([(x, vec![3.0, -1.0, 2.0, 5.0, 0.0])]).unwrap();
    monitor::robustness(&spec, spec.requirements[0].formula, &trace).unwrap()
}

#[test]
fn every_operator_from_text() {
    let cases: &[(&str, [f64; 5])] = &[
        ("x >= 1", [2.0, -2.0, 1.0, 4.0, -1.0]),
        ("x <= 1", [-2.0, 2.0, -1.0, -4.0, 1.0]),
        ("x == 2", [-1.0, -3.0, 0.0, -3.0, -2.0]),
        ("!(x >= 1)", [-2.0, 2.0, -1.0, -4.0, 1.0]),
        ("x >= 1 && x <= 4", [1.0, -2.0, 1.0, -1.0, -1.0]),
        ("x >= 1 || x <= 4", [2.0, 5.0, 2.0, 4.0, 4.0]),
        ("x >= 1 -> x <= 4", [1.0, 5.0, 2.0, -1.0, 4.0]),
        ("x >= 1 <-> x <= 4", [-1.0, -7.0, -1.0, -5.0, -5.0]),
        ("always[1 s, 2 s] (x >= 1)", [-2.0, 1.0, -1.0, -1.0, INF]),
        ("eventually[1 s, 2 s] (x >= 1)", [1.0, 4.0, 4.0, -1.0, NINF]),
        ("always[0 s, end] (x >= 1)", [-2.0, -2.0, -1.0, -1.0, -1.0]),
        (
            "eventually[2 s, end] (x >= 1)",
            [4.0, 4.0, -1.0, NINF, NINF],
        ),
        (
            "(x >= 1) until[0 s, 2 s] (x <= 1)",
            [2.0, 2.0, 1.0, 1.0, 1.0],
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
        (
            "(x >= 1) since[0 s, 1 s] (x <= 1)",
            [-2.0, 2.0, 1.0, -1.0, 1.0],
        ),
    ];
    for (formula, expected) in cases {
        assert_eq!(rob(formula), expected, "{formula}");
    }
}

/// The paper's specs (specs/warm_water.stl) on a short hand-made run at h = 60 s.
#[test]
fn warm_water_specs() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("specs/warm_water.stl"),
    )
    .unwrap();
    let spec = check(&text);
    let id = |n: &str| spec.signal_by_name(n).unwrap();
    // phi1 = always[420 s, end] (y >= 40 degC): from sample 7 on, min(y) - 40 = 1.5.
    let y = vec![20.0, 25.0, 30.0, 35.0, 38.0, 39.0, 39.5, 41.5, 42.0, 43.0];
    // phi2 = always[0 s, end] (off || on): u = 0 is neither (off is 0.001 < u < 0.01).
    let u = vec![22.0, 22.0, 22.0, 22.0, 22.0, 22.0, 0.005, 0.005, 0.0, 0.005];
    let w = vec![5.0; 10];
    let trace = Trace::new([(id("u"), u), (id("y"), y), (id("w"), w)]).unwrap();
    let v = monitor::evaluate(&spec, &trace).unwrap();
    let names: Vec<_> = v.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["phi1", "phi2"]);
    assert!(v[0].satisfied);
    approx::assert_relative_eq!(v[0].robustness, 1.5, epsilon = 1e-12);
    assert!(!v[1].satisfied);
    // At u = 0: off scores min(0 - 0.001, 0.01 - 0) = -0.001, on scores 0 - 21.2.
    approx::assert_relative_eq!(v[1].robustness, -0.001, epsilon = 1e-12);
}

/// Compound units (`m/s`, `m/s^2`) and the spec's own (`unit rpm = ...;`) convert as the
/// table's do: robustness is in the comparison's left unit, whatever unit the right side
/// is written in.
#[test]
fn compound_and_declared_units_convert() {
    let spec = check(
        "period 1 s;\n\
         unit rpm = 0.10471975512 rad/s;\n\
         unit ft = 0.3048 m;\n\
         output w : rad/s;\n\
         output v : m/s;\n\
         output h : ft;\n\
         spec fast = w >= 300 rpm;\n\
         spec slow = v <= 3.6 m/s && v <= 1 mps;\n\
         spec deep = h >= 3 m;\n",
    );
    let id = |n: &str| spec.signal_by_name(n).unwrap();
    let trace = Trace::new([
        (id("w"), vec![32.0, 31.0]),
        (id("v"), vec![0.5, 2.0]),
        (id("h"), vec![11.0, 9.0]),
    ])
    .unwrap();
    let rob = |i: usize| monitor::robustness(&spec, spec.requirements[i].formula, &trace).unwrap();
    let rpm_300 = 300.0 * 0.10471975512;
    let fast = rob(0);
    assert!((fast[0] - (32.0 - rpm_300)).abs() < 1e-9, "{fast:?}");
    assert!(fast[1] < 0.0);
    let slow = rob(1);
    assert!(
        (slow[0] - 0.5).abs() < 1e-12 && (slow[1] + 1.0).abs() < 1e-12,
        "{slow:?}"
    );
    // 3 m is 9.8425 ft.
    let deep = rob(2);
    assert!((deep[0] - (11.0 - 3.0 / 0.3048)).abs() < 1e-9, "{deep:?}");
    assert!(deep[1] < 0.0);
    assert_eq!(spec.signal(id("v")).unit.as_deref(), Some("m/s"));
}
