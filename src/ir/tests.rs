//! Unit tests of the lowering: NNF, flattening, folding, `end`.

use super::*;
use crate::hir::{Affine, FormulaNode, Interval, Predicate, Requirement, Role, Signal, Spec};

struct B(Spec);

impl B {
    fn new() -> B {
        B(Spec {
            period_s: 1.0,
            signals: vec![Signal {
                name: "x".into(),
                role: Role::Output,
                unit: None,
                range: None,
                span: Span::default(),
            }],
            params: Vec::new(),
            formulas: Vec::new(),
            requirements: Vec::new(),
        })
    }

    fn push(&mut self, kind: Formula) -> FormulaId {
        let id = FormulaId(u32::try_from(self.0.formulas.len()).unwrap_or(u32::MAX));
        self.0.formulas.push(FormulaNode {
            kind,
            span: Span::default(),
        });
        id
    }

    /// `x + c op 0`.
    fn pred(&mut self, c: f64, op: CmpOp) -> FormulaId {
        self.push(Formula::Predicate(Predicate {
            expr: Affine {
                terms: vec![(SignalId(0), 1.0)],
                constant: c,
            },
            op,
        }))
    }

    fn lower(mut self, root: FormulaId, end: u32) -> Program {
        self.0.requirements.push(Requirement {
            name: "r".into(),
            formula: root,
            span: Span::default(),
        });
        match lower(&self.0, &LowerOptions { end }) {
            Ok(p) => p,
            Err(e) => panic!("{e}"),
        }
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
    let mut b = B::new();
    let a = b.pred(-1.0, CmpOp::Ge);
    let c = b.pred(-3.0, CmpOp::Lt);
    let u = b.push(Formula::Until(
        Interval {
            lo: 0,
            hi: Bound::End,
        },
        a,
        c,
    ));
    let n = b.push(Formula::Not(u));
    let p = b.lower(n, 5);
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
    let mut b = B::new();
    let e = b.pred(-2.0, CmpOp::Eq);
    let n = b.push(Formula::Not(e));
    let p = b.lower(n, 0);
    let NodeKind::Or(ops) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    let strict: Vec<bool> = ops.iter().map(|&o| pred(&p, o).strict).collect();
    assert_eq!(strict, [true, true]);
}

#[test]
fn junctions_flatten_and_fold() {
    // (x >= 0 || (x >= 1 || false)) || !(true && x >= 2)  ==  or(x>=0, x>=1, x<2)
    let mut b = B::new();
    let p0 = b.pred(0.0, CmpOp::Ge);
    let p1 = b.pred(-1.0, CmpOp::Ge);
    let f = b.push(Formula::False);
    let inner = b.push(Formula::Or(vec![p1, f]));
    let left = b.push(Formula::Or(vec![p0, inner]));
    let t = b.push(Formula::True);
    let p2 = b.pred(-2.0, CmpOp::Ge);
    let conj = b.push(Formula::And(vec![t, p2]));
    let neg = b.push(Formula::Not(conj));
    let all = b.push(Formula::Or(vec![left, neg]));
    let p = b.lower(all, 0);
    let NodeKind::Or(ops) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    assert_eq!(ops.len(), 3);
}

#[test]
fn implication_and_equivalence_expand() {
    let mut b = B::new();
    let a = b.pred(0.0, CmpOp::Ge);
    let c = b.pred(-1.0, CmpOp::Le);
    let imp = b.push(Formula::Implies(a, c));
    let iff = b.push(Formula::Iff(a, c));
    let both = b.push(Formula::And(vec![imp, iff]));
    let p = b.lower(both, 0);
    // (!a || c) && (!a || c) && (a || !c): the repeated disjunction is shared.
    let NodeKind::And(ops) = root(&p).clone() else {
        panic!("{:?}", root(&p))
    };
    assert_eq!(ops.len(), 2);
}

#[test]
fn windows_are_clamped_to_end() {
    let mut b = B::new();
    let a = b.pred(0.0, CmpOp::Ge);
    let ev = b.push(Formula::Eventually(
        Interval {
            lo: 2,
            hi: Bound::Samples(50),
        },
        a,
    ));
    let p = b.lower(ev, 7);
    assert!(matches!(
        root(&p),
        NodeKind::Eventually(Window { lo: 2, hi: 7 }, _)
    ));
}

#[test]
fn dangling_ids_are_errors() {
    let mut b = B::new();
    let bad = b.push(Formula::Not(FormulaId(5)));
    b.0.requirements.push(Requirement {
        name: "r".into(),
        formula: bad,
        span: Span::default(),
    });
    assert!(matches!(
        lower(&b.0, &LowerOptions { end: 0 }),
        Err(LowerError::DanglingFormula { formula: 5 })
    ));
}
