//! Unit tests of expression plants: the parser's precedence, the tape's values and domain
//! faults, and the automatic derivatives against central finite differences.

use proptest::prelude::*;

use super::tape::{self, FaultKind, Point, Program};
use super::units::Quantity;
use super::{Placement, Resolved, parse::parse};
use crate::plant::{ExprError, Plant, PlantError};

/// `x`, `y` (variables 0 and 1, pure numbers) and `k = 2` (a plain constant).
fn resolve(name: &str) -> Option<Resolved> {
    match name {
        "x" => Some(Resolved::Variable {
            index: 0,
            unit: Quantity::ONE,
        }),
        "y" => Some(Resolved::Variable {
            index: 1,
            unit: Quantity::ONE,
        }),
        "k" => Some(Resolved::Constant {
            value: 2.0,
            unit: None,
        }),
        _ => None,
    }
}

fn program(text: &str) -> Program {
    let file = format!("\"{text}\"");
    let placement = Placement::new("test", &file, text, 0..file.len());
    let tree = parse(text, &placement).unwrap();
    tape::compile(&tree, &resolve).unwrap()
}

fn eval(text: &str, x: f64, y: f64) -> f64 {
    program(text)
        .eval(Point {
            x: &[x, y],
            u: &[],
            w: &[],
        })
        .unwrap()
}

#[test]
fn precedence_and_associativity() {
    let cases = [
        ("1 + 2 * 3", 7.0),
        ("(1 + 2) * 3", 9.0),
        ("-2^2", -4.0),
        ("(-2)^2", 4.0),
        ("2^3^2", 512.0),
        ("2^-1", 0.5),
        ("2^-1^2", 0.5),
        ("8 / 4 / 2", 1.0),
        ("1 - 2 - 3", -4.0),
        ("2 * -3", -6.0),
        ("--2", 2.0),
        ("k * 1.5e1", 30.0),
        ("pow(2, 10)", 1024.0),
        ("min(3, k) + max(3, k)", 5.0),
        (
            "exp(0) + log(1) + sin(0) + cos(0) + tanh(0) + abs(-4) + sqrt(9)",
            9.0,
        ),
        (".5 + 1.", 1.5),
    ];
    for (text, expected) in cases {
        assert_eq!(eval(text, 0.0, 0.0), expected, "{text}");
    }
    assert_eq!(eval("x * y - x / y", 3.0, 2.0), 4.5);
    assert_eq!(eval("-x^2", 3.0, 0.0), -9.0);
}

#[test]
fn constants_are_folded_and_variables_are_not() {
    let p = program("k * 3 + sqrt(16)");
    assert_eq!(p.op(p_last(&p)), Some(tape::Op::Const(10.0)));
    let p = program("x * (k + 1)");
    assert!(matches!(p.op(p_last(&p)), Some(tape::Op::Mul(..))));
}

fn p_last(p: &Program) -> usize {
    (0..).take_while(|&k| p.op(k).is_some()).last().unwrap()
}

#[test]
fn domain_faults_are_typed() {
    let fault = |text: &str, x: f64| {
        program(text)
            .eval(Point {
                x: &[x, 1.0],
                u: &[],
                w: &[],
            })
            .unwrap_err()
            .kind
    };
    assert_eq!(fault("sqrt(x)", -1.0), FaultKind::SqrtNegative);
    assert_eq!(fault("log(x)", 0.0), FaultKind::LogNonPositive);
    assert_eq!(fault("1 / x", 0.0), FaultKind::DivisionByZero);
    assert_eq!(fault("x ^ -1", 0.0), FaultKind::DivisionByZero);
    assert_eq!(fault("x ^ 0.5", -2.0), FaultKind::NegativeBase);
    assert_eq!(fault("exp(x)", 1000.0), FaultKind::NonFinite);
    // Folded constants that leave the domain stay operations and fault when evaluated.
    assert_eq!(fault("x + sqrt(-1)", 0.0), FaultKind::SqrtNegative);
    // An integer power of a negative base is defined.
    assert_eq!(eval("x ^ 3", -2.0, 0.0), -8.0);
    // The derivative of `sqrt` at 0 is infinite unless its argument is constant there.
    let mut grad = [0.0; 2];
    let at = Point {
        x: &[0.0, 1.0],
        u: &[],
        w: &[],
    };
    assert_eq!(
        program("sqrt(x)")
            .eval_gradient(at, &mut grad)
            .unwrap_err()
            .kind,
        FaultKind::NonFiniteDerivative
    );
    assert_eq!(
        program("sqrt(max(x, 0))").eval_gradient(at, &mut grad),
        Ok(0.0)
    );
    assert_eq!(grad, [0.0, 0.0]);
}

/// An expression over `x` and `y` with every function, smooth away from `x = 0` and
/// `x = y` (the kinks of `abs` and `max`).
const SMOOTH: &str = "sqrt(x*x + y*y + 1) * exp(-0.1*x) + sin(x)*cos(y) + tanh(x - y) \
    + abs(x) + max(x, y)^2 - min(x, 2*y) + log(2 + x^2) + pow(x^2 + 1, 0.7) + x / (y^2 + 1) \
    + (x^2 + 3)^y - k^x";

/// Central differences: step relative to the variable (cube root of the machine epsilon
/// balances truncation and rounding for a second-order formula); the agreement needed is
/// that of the formula, about `h^2` relative.
const FD_STEP: f64 = 1e-5;
const FD_TOLERANCE: f64 = 1e-6;

proptest! {
    #[test]
    fn automatic_derivatives_match_central_differences(
        x in -3.0..3.0_f64,
        y in -2.0..2.0_f64,
    ) {
        prop_assume!(x.abs() > 1e-3 && (x - y).abs() > 1e-3 && (x - 2.0 * y).abs() > 1e-3);
        let p = program(SMOOTH);
        let mut grad = [0.0; 2];
        let value = p.eval_gradient(Point { x: &[x, y], u: &[], w: &[] }, &mut grad).unwrap();
        prop_assert_eq!(value, eval(SMOOTH, x, y));
        for (j, g) in grad.iter().enumerate() {
            let h = FD_STEP * (1.0 + [x, y][j].abs());
            let at = |d: f64| {
                let mut v = [x, y];
                v[j] += d;
                eval(SMOOTH, v[0], v[1])
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            prop_assert!((g - fd).abs() <= FD_TOLERANCE * (1.0 + fd.abs()), "d/d{}: AD {} FD {}", ["x", "y"][j], g, fd);
        }
    }

    #[test]
    fn no_text_makes_the_parser_panic(text in "[ -~]{0,40}") {
        let file = format!("'{text}'");
        let placement = Placement::new("fuzz", &file, &text, 0..file.len());
        if let Ok(tree) = parse(&text, &placement) {
            let _ = tape::compile(&tree, &resolve);
        }
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    let deep = format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000));
    let file = format!("\"{deep}\"");
    let placement = Placement::new("deep", &file, &deep, 0..file.len());
    assert!(matches!(
        parse(&deep, &placement),
        Err(ExprError::TooDeep { .. })
    ));
    let powers = format!("x{}", "^x".repeat(10_000));
    let file = format!("\"{powers}\"");
    let placement = Placement::new("deep", &file, &powers, 0..file.len());
    assert!(matches!(
        parse(&powers, &placement),
        Err(ExprError::TooDeep { .. })
    ));
    let negations = format!("{}x", "-".repeat(10_000));
    let file = format!("\"{negations}\"");
    let placement = Placement::new("deep", &file, &negations, 0..file.len());
    assert!(matches!(
        parse(&negations, &placement),
        Err(ExprError::TooDeep { .. })
    ));
}

#[test]
fn spans_point_into_the_file() {
    let file = "der = \"1 + sqr(x)\"";
    let start = file.find('"').unwrap();
    let placement = Placement::new("f.toml", file, "1 + sqr(x)", start..file.len());
    let Err(ExprError::UnknownFunction { at, help, .. }) = parse("1 + sqr(x)", &placement) else {
        panic!("expected an unknown function");
    };
    assert_eq!(&file[at.offset()..at.offset() + at.len()], "sqr");
    assert_eq!(help, "did you mean `sqrt`?");
    // A string with an escape is labelled whole.
    let file = "der = \"1 + \\u0073qr(x)\"";
    let start = file.find('"').unwrap();
    let placement = Placement::new("f.toml", file, "1 + sqr(x)", start..file.len());
    let Err(ExprError::UnknownFunction { at, .. }) = parse("1 + sqr(x)", &placement) else {
        panic!("expected an unknown function");
    };
    assert_eq!((at.offset(), at.len()), (start, file.len() - start));
}

#[test]
fn multi_line_strings_and_other_characters_are_placed_exactly() {
    let file = "der = \'\'\'\n1 +\n  sqr(x)\'\'\'";
    let value = "1 +\n  sqr(x)";
    let start = file.find('\'').unwrap();
    let placement = Placement::new("f.toml", file, value, start..file.len());
    let Err(ExprError::UnknownFunction { at, .. }) = parse(value, &placement) else {
        panic!("expected an unknown function");
    };
    assert_eq!(&file[at.offset()..at.offset() + at.len()], "sqr");
    let file = "der = \"1 + é\"";
    let start = file.find('"').unwrap();
    let placement = Placement::new("f.toml", file, "1 + é", start..file.len());
    let Err(ExprError::Syntax { at, found, .. }) = parse("1 + é", &placement) else {
        panic!("expected a syntax error");
    };
    assert_eq!(found, "`é`");
    assert_eq!(&file[at.offset()..at.offset() + at.len()], "é");
}

/// A one-state plant with `der(h) = der`.
fn tank(der: &str) -> Result<Plant, PlantError> {
    Plant::from_toml_str(
        &format!(
            r#"name = "tank"
schema = "stlc.plant"
version = 1
form = "expr"
[time]
unit = "s"
[constants]
A = {{ value = 10.0, unit = "cm^2" }}
a = {{ value = 0.1, unit = "cm^2" }}
g = {{ value = 981.0, unit = "cm/s^2" }}
L = {{ value = 0.5, unit = "m" }}
[[state]]
name = "h"
unit = "cm"
[input]
name = "q"
unit = "cm^3/s"
[disturbance]
name = "d"
unit = "cm^3/s"
[output]
name = "y"
unit = "cm"
expr = "h"
[[equation]]
state = "h"
der = "{der}"
"#
        ),
        "tank.toml",
    )
}

#[test]
fn units_are_checked() {
    assert!(tank("(q + d - a * sqrt(2 * g * h)) / A").is_ok());
    let code = |der: &str| {
        let e = tank(der).unwrap_err();
        miette::Diagnostic::code(&e)
            .map(|c| c.to_string())
            .unwrap_or_default()
    };
    assert_eq!(code("(q - h) / A"), "stlc::plant::unit_mismatch");
    // Same dimension, other scale: `m` and `cm` are not added unconverted.
    assert_eq!(code("h - L"), "stlc::plant::unit_mismatch");
    assert_eq!(
        code("q / A * exp(-h / L)"),
        "stlc::plant::not_dimensionless"
    );
    assert_eq!(code("q / A * exp(h)"), "stlc::plant::not_dimensionless");
    assert_eq!(code("sqrt(h)"), "stlc::plant::fractional_unit");
    assert_eq!(code("q * A"), "stlc::plant::equation_unit");
    assert_eq!(code("h ^ (q / q)"), "stlc::plant::variable_exponent");
    assert_eq!(code("q / A + h"), "stlc::plant::unit_mismatch");
    // Literals take the unit their context needs; a dimensionless ratio may be powered.
    assert!(tank("(q - 2.5) / A - 0.01").is_ok());
    // A ratio of `cm` to `m` is a pure number only up to the scale 0.01, which the
    // unconverted evaluation would drop: refused, however the literals are meant.
    assert!(tank("q / A * exp(-h / (100 * L))").is_err());
    assert!(tank("q / A * (h / h) ^ (q / q)").is_ok());
    assert!(tank("q / A * (h / h) ^ 2").is_ok());
}

#[test]
fn outputs_must_be_linear() {
    let with_output = |expr: &str| {
        let text = format!(
            r#"name = "tank"
schema = "stlc.plant"
version = 1
form = "expr"
[time]
unit = "s"
[constants]
T = {{ value = 1.0, unit = "s" }}
[[state]]
name = "h"
unit = "cm"
[input]
name = "q"
unit = "cm/s"
[disturbance]
name = "d"
unit = "cm"
[output]
name = "y"
unit = "cm"
expr = "{expr}"
[[equation]]
state = "h"
der = "q - h / T / 100"
"#
        );
        Plant::from_toml_str(&text, "tank.toml")
    };
    let p = with_output("0.5 * h + h / 2").unwrap();
    assert_eq!(p.outputs()[0].coefficients, vec![1.0]);
    assert!(p.outputs()[0].feedthrough.is_empty());
    let p = with_output("h - 2 * q * T").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.outputs()[0].feedthrough, vec![-2.0]);
    for bad in ["sqrt(h * h)", "h * h / h", "h + 1", "h + d"] {
        assert!(
            matches!(
                with_output(bad),
                Err(PlantError::Expr(ExprError::OutputNotLinear { .. }))
            ),
            "{bad}"
        );
    }
}

#[test]
fn a_level_below_zero_is_a_domain_error_naming_the_state_and_time() {
    // Draining without `max`: the level reaches 0 in finite time (2 A sqrt(h0) / (a sqrt(2 g))
    // = 14.3 s from 10 cm), and the evaluations below it are outside the domain of `sqrt`.
    let p = tank("(q - a * sqrt(2 * g * h)) / A").unwrap();
    let err = p
        .simulate_signals(
            &[10.0],
            &vec![(vec![0.0], vec![0.0]); 20],
            10.0,
            &Default::default(),
        )
        .unwrap_err();
    let PlantError::Expr(ExprError::Domain { state, t_s, .. }) = &err else {
        panic!("{err:?}");
    };
    assert_eq!(state, "h");
    let t = t_s.unwrap();
    assert!((13.0..16.0).contains(&t), "t = {t}");
    // With `max` the tank empties and stays empty.
    let p = tank("(q - a * sqrt(2 * g * max(h, 0))) / A").unwrap();
    let states = p
        .simulate_signals(
            &[10.0],
            &vec![(vec![0.0], vec![0.0]); 20],
            10.0,
            &Default::default(),
        )
        .unwrap();
    let last = states.last().unwrap()[0];
    assert!(last.abs() < 1e-6, "h = {last}");
}

#[test]
fn declarations_are_checked() {
    let code = |e: PlantError| {
        miette::Diagnostic::code(&e)
            .map(|c| c.to_string())
            .unwrap_or_default()
    };
    let edit = |from: &str, to: &str| {
        let text = r#"name = "tank"
schema = "stlc.plant"
version = 1
form = "expr"
[time]
unit = "s"
[constants]
A = 10.0
[[state]]
name = "h"
unit = "cm"
[input]
name = "q"
unit = "cm/s"
[disturbance]
name = "d"
unit = "cm/s"
[output]
name = "y"
unit = "cm"
expr = "h"
[[equation]]
state = "h"
der = "q + d - q / A"
"#
        .replacen(from, to, 1);
        Plant::from_toml_str(&text, "tank.toml")
    };
    // A plain constant is a pure number in products.
    assert!(edit("", "").is_ok());
    assert_eq!(
        code(edit("A = 10.0", "A = nan").unwrap_err()),
        "stlc::plant::bad_constant"
    );
    assert_eq!(
        code(edit("A = 10.0", "h = 10.0").unwrap_err()),
        "stlc::plant::duplicate_variable"
    );
    assert_eq!(
        code(edit("A = 10.0", "\"a b\" = 1.0").unwrap_err()),
        "stlc::plant::bad_constant"
    );
    assert_eq!(
        code(edit("state = \"h\"", "state = \"hh\"").unwrap_err()),
        "stlc::plant::unknown_name"
    );
    assert_eq!(
        code(edit("[[equation]]\nstate = \"h\"\nder = \"q + d - q / A\"\n", "").unwrap_err()),
        "stlc::plant::syntax"
    );
    let twice =
        "[[equation]]\nstate = \"h\"\nder = \"q\"\n[[equation]]\nstate = \"h\"\nder = \"q\"\n";
    assert_eq!(
        code(
            edit(
                "[[equation]]\nstate = \"h\"\nder = \"q + d - q / A\"\n",
                twice
            )
            .unwrap_err()
        ),
        "stlc::plant::equation_count"
    );
    // The polynomial form's keys are not read in this one.
    assert_eq!(
        code(edit("der = \"q + d - q / A\"", "terms = []").unwrap_err()),
        "stlc::plant::syntax"
    );
    assert_eq!(
        code(edit("unit = \"cm/s\"", "unit = \"cm^\"").unwrap_err()),
        "stlc::plant::unknown_unit"
    );
}

#[test]
fn an_infinite_derivative_stops_only_the_method_that_needs_it() {
    use crate::plant::{DomainFault, IntegratorOptions, Method};
    // `sqrt(h)` at an empty tank: the value is 0, the derivative infinite.
    let p = tank("(q - a * sqrt(2 * g * h)) / A").unwrap();
    let filling = [(vec![1.0], vec![0.0])];
    // The stiffness test cannot use the Jacobian there and takes the explicit method.
    let states = p
        .simulate_signals(&[0.0], &filling, 10.0, &IntegratorOptions::default())
        .unwrap();
    assert!(states[1][0] > 0.0);
    // The implicit method needs it: a domain error naming the derivative.
    let implicit = IntegratorOptions {
        method: Method::Implicit,
        ..IntegratorOptions::default()
    };
    let err = p
        .simulate_signals(&[0.0], &filling, 10.0, &implicit)
        .unwrap_err();
    let PlantError::Expr(ExprError::Domain { reason, state, .. }) = &err else {
        panic!("{err:?}");
    };
    assert_eq!(state, "h");
    assert_eq!(
        *reason,
        DomainFault::NonFiniteDerivative { operation: "sqrt" }
    );
    // With `max`, the derivative at 0 is 0 by convention and both methods run.
    let p = tank("(q - a * sqrt(2 * g * max(h, 0))) / A").unwrap();
    assert!(
        p.simulate_signals(&[0.0], &filling, 10.0, &implicit)
            .is_ok()
    );
}
