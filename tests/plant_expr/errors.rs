//! Rendered diagnostics of expression plants (the plain, colourless miette rendering a user
//! sees): each case is `plants/two-tanks.toml` with one line changed, so the labels point
//! into a real file.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, clippy::expect_used)]

use crate::common::render_at;
use miette::Diagnostic;
use stlc::plant::{ExprError, IntegratorOptions, Plant, PlantError};

const TWO_TANKS: &str = include_str!("../../plants/two-tanks.toml");
const H1_EQUATION: &str = "der = \"(q1 - a1 * sqrt(2 * g * max(h1, 0))) / A1\"";

fn render(e: &dyn Diagnostic) -> String {
    // The equations make long source lines: a wider page keeps them on one line.
    render_at(e, 100)
}

/// The two-tank file with `old` replaced by `new` (which must occur once).
fn edited(old: &str, new: &str) -> String {
    assert_eq!(TWO_TANKS.matches(old).count(), 1, "{old}");
    TWO_TANKS.replace(old, new)
}

fn load_err(text: &str) -> PlantError {
    Plant::from_toml_str(text, "two-tanks.toml").unwrap_err()
}

#[test]
fn rendered_expression_errors() {
    let with_h1 = |der: &str| load_err(&edited(H1_EQUATION, &format!("der = \"{der}\"")));
    let cases: Vec<(&str, PlantError)> = vec![
        (
            "parse error: a parenthesis not closed",
            with_h1("(q1 - a1 * sqrt(2 * g * max(h1, 0)) / A1"),
        ),
        ("parse error: two operators", with_h1("(q1 - * a1) / A1")),
        (
            "unknown name, with a suggestion",
            with_h1("(q1 - a1 * sqrt(2 * g * max(hl, 0))) / A1"),
        ),
        (
            "unknown name, without one",
            with_h1("(q1 - a1 * sqrt(2 * g * max(level, 0))) / A1"),
        ),
        (
            "unknown function",
            with_h1("(q1 - a1 * sqr(2 * g * max(h1, 0))) / A1"),
        ),
        (
            "wrong argument count",
            with_h1("(q1 - a1 * sqrt(2 * g * max(h1))) / A1"),
        ),
        ("units: a flow minus a level", with_h1("(q1 - h1) / A1")),
        (
            "units: the derivative in the wrong unit",
            with_h1("q1 - a1 * sqrt(2 * g * max(h1, 0))"),
        ),
        (
            "units: sqrt of a level",
            with_h1("(q1 - a1 * sqrt(h1)) / A1"),
        ),
        (
            "unknown unit",
            load_err(&edited("unit = \"cm/s^2\"", "unit = \"furlong/s^2\"")),
        ),
        (
            "unknown unit, with a suggestion",
            load_err(&edited("unit = \"cm/s^2\"", "unit = \"cn/s^2\"")),
        ),
        (
            "output not linear",
            load_err(&edited("expr = \"h2\"", "expr = \"sqrt(h1 * h2)\"")),
        ),
        (
            "output with an offset",
            load_err(&edited("expr = \"h2\"", "expr = \"h2 - 5\"")),
        ),
    ];
    let text: String = cases
        .iter()
        .map(|(name, e)| format!("----- {name}\n{}\n", render(e)))
        .collect();
    insta::assert_snapshot!(text);
}

#[test]
fn rendered_domain_error_names_the_state_and_the_time() {
    // Torricelli's law without `max`, started from a level slightly below 0 (a noisy
    // measurement): `sqrt` of a negative number at the first evaluation.
    let text = edited(H1_EQUATION, "der = \"(q1 - a1 * sqrt(2 * g * h1)) / A1\"");
    let plant =
        Plant::from_toml_str(&text, "two-tanks.toml").unwrap_or_else(|e| panic!("{}", render(&e)));
    let schedule = vec![(vec![10.0, 1.0], vec![0.0]); 3];
    let err = plant
        .simulate_signals(&[-0.5, 2.0], &schedule, 10.0, &IntegratorOptions::default())
        .unwrap_err();
    let PlantError::Expr(ExprError::Domain { state, t_s, .. }) = &err else {
        panic!("{}", render(&err));
    };
    assert_eq!((state.as_str(), *t_s), ("h1", Some(0.0)));
    insta::assert_snapshot!(render(&err));
}
