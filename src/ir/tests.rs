//! Unit tests of the lowering: NNF, flattening, folding, `end`. The specs are `.stl` text
//! through the front end, so the HIR they lower is what `check` really builds.

use super::*;
use crate::check::{CheckOptions, check_source};
use crate::hir::{FormulaNode, Spec};
use crate::span::Source;

/// Checks a spec over one unitless output `x` sampled every second: the `let` lines, then
/// `spec r = FORMULA;`.
fn check(lets: &str, formula: &str) -> Spec {
    let text = format!("period 1 s;\noutput x;\n{lets}\nspec r = {formula};\n");
    let src = Source::new("test.stl", text.as_str());
    let checked = check_source(&src, &CheckOptions::default());
    match checked.spec {
        Some(spec) => spec,
        None => panic!("{}", checked.diagnostics.render_plain(&src)),
    }
}

/// Lowers `spec r = FORMULA;` (after `lets`) with the run's last sample `end`.
fn lower_formula(lets: &str, formula: &str, end: u32) -> Program {
    match lower(&check(lets, formula), &LowerOptions { end }) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn root(p: &Program) -> &NodeKind {
    let id = p.requirements.first().map_or(NodeId(u32::MAX), |r| r.node);
    match p.node(id) {
        Some(n) => &n.kind,
        None => panic!("no root"),
    }
}

fn pred(p: &Program, id: NodeId) -> &Pred {
    match p.node(id).map(|n| &n.kind) {
        Some(NodeKind::Pred(pr)) => pr,
        other => panic!("not a predicate: {other:?}"),
    }
}

#[test]
fn negation_reaches_the_predicates() {
    // !(x >= 1 until[0, end] x < 3) == (x < 1) release (x >= 3)  ==  (-x + 1 > 0) R (x - 3 >= 0)
    let p = lower_formula("", "!((x >= 1) until[0 s, end] (x < 3))", 5);
    let NodeKind::Release(w, l, r) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    assert_eq!(w, Window { lo: 0, hi: 5 });
    let (l, r) = (pred(&p, l), pred(&p, r));
    assert_eq!(
        (l.terms.as_slice(), l.constant, l.strict),
        (&[(SignalId(0), -1.0)][..], 1.0, true)
    );
    assert_eq!(
        (r.terms.as_slice(), r.constant, r.strict),
        (&[(SignalId(0), 1.0)][..], -3.0, false)
    );
}

#[test]
fn equality_and_its_negation() {
    let p = lower_formula("", "!(x == 2)", 0);
    let NodeKind::Or(ops) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    let strict: Vec<bool> = ops.iter().map(|&o| pred(&p, o).strict).collect();
    assert_eq!(strict, [true, true]);
}

#[test]
fn junctions_flatten_and_fold() {
    // The constants fold away and the nested disjunctions flatten: or(x >= 0, x >= 1, x < 2).
    let p = lower_formula("", "(x >= 0 || (x >= 1 || false)) || !(true && x >= 2)", 0);
    let NodeKind::Or(ops) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    assert_eq!(ops.len(), 3);
}

#[test]
fn implication_and_equivalence_expand() {
    let p = lower_formula(
        "let a = x >= 0;\nlet c = x <= 1;",
        "(a -> c) && (a <-> c)",
        0,
    );
    // (!a || c) && (!a || c) && (a || !c): the repeated disjunction is shared.
    let NodeKind::And(ops) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    assert_eq!(ops.len(), 2);
}

#[test]
fn windows_are_clamped_to_end() {
    let p = lower_formula("", "eventually[2 s, 50 s] (x >= 0)", 7);
    assert!(matches!(
        root(&p),
        NodeKind::Eventually(Window { lo: 2, hi: 7 }, _)
    ));
}

#[test]
fn dangling_ids_are_errors() {
    // `check` never builds a dangling id: corrupt a checked spec by hand.
    let mut spec = check("", "x >= 0");
    let bad = FormulaId(u32::try_from(spec.formulas.len()).unwrap_or(u32::MAX));
    spec.formulas.push(FormulaNode {
        kind: Formula::Not(FormulaId(99)),
        span: Span::default(),
    });
    if let Some(r) = spec.requirements.first_mut() {
        r.formula = bad;
    }
    assert!(matches!(
        lower(&spec, &LowerOptions { end: 0 }),
        Err(LowerError::DanglingFormula { formula: 99 })
    ));
}

#[test]
fn a_long_chain_of_nested_junctions_flattens_into_bounded_lists() {
    const LETS: usize = 3_000;
    let mut lets = String::from("let a0 = x >= 0;\n");
    for i in 1..LETS {
        lets.push_str(&format!("let a{i} = a{} && x >= {i};\n", i - 1));
    }
    let p = lower_formula(&lets, &format!("a{}", LETS - 1), 0);
    let lists = p.nodes.iter().filter_map(|n| match &n.kind {
        NodeKind::And(cs) | NodeKind::Or(cs) => Some(cs.len()),
        _ => None,
    });
    let (longest, total) = lists.fold((0, 0), |(m, t), len| (len.max(m), t + len));
    // A junction takes at most the bound from the nested one, plus its own predicate.
    assert_eq!(longest, MAX_FLATTENED_OPERANDS + 1);
    // Unbounded, the chain's junctions would hold LETS^2 / 2 = 4.5 million operands.
    assert!(total <= LETS * MAX_FLATTENED_OPERANDS / 2 + LETS, "{total}");
    // Still a conjunction at the root, over predicates and nested conjunctions.
    let NodeKind::And(cs) = root(&p) else {
        panic!("{:?}", root(&p))
    };
    assert!(cs.len() <= MAX_FLATTENED_OPERANDS + 1);
}
