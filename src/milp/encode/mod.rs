//! The STL encoder: [`Program`] + [`TrajectorySource`] → rows and columns in a [`MilpModel`].
//!
//! Both encodings are one-sided (the formula is in negation normal form, so every subformula
//! occurs positively): the MILP only needs "if this literal is 1, the subformula holds" (boolean)
//! or "if this literal is 1, `rho` is at most the subformula's robustness" (robust).
//!
//! - A guard literal is an affine expression in the model's columns, at most 1; the encoding of
//!   an item under it promises "literal = 1 ⇒ the item holds". A row is guarded with a big-M
//!   derived from bounds, so that a literal `<= 0` relaxes it completely.
//! - Conjunctions and `always` pass their literal down unchanged: no binary.
//! - The *own literal* of a (subformula, sample) is created once and shared by every parent
//!   that needs it. It is in `[0, 1]` and promises "positive ⇒ the item holds": a binary for a
//!   predicate or a conjunction over predicates (whose rows it guards), a continuous column
//!   for a disjunction (`z <= sum(operands' own literals)`) or for a conjunction whose operands
//!   have own literals (`z <= each`).
//! - A disjunction of `n` operands under `lit` uses the own literals of `n - 1` of them and
//!   passes `lit - sum(others)` to the last one, which therefore needs no own literal: one
//!   binary for the warm-water `phi2` per sample. When `lit = 1`, either some other operand's
//!   literal is positive (it holds) or the last one gets exactly 1.
//! - Known samples fold at compile time; so do predicates decided by the bounds.
//!
//! Completeness: for a trajectory that satisfies the spec, setting every own literal to 1
//! exactly where its item holds (0 elsewhere) makes every guard literal an integer `<= 1`, and
//! every row is then either enforced on a true item or fully relaxed.
//!
//! The semantics are the monitor's: windows are truncated at `end` and at sample 0, `until`
//! needs its left operand on `[i, t-1]`, `since` on `[t+1, i]`; strict inequalities hold by at
//! least [`STRICT_MARGIN`] in the boolean encoding.
//!
//! Layout: this file holds the entry point, the encoder's state and its item types; the
//! encoder's methods are split by concern into `structure` (an item's operands), `fold`
//! (constant folding and predicate values), `imply` (guard literal ⇒ item), `literal` (the
//! shared cache of own literals) and `rows` (guarded rows, big-M, names and provenance).

// Small keys hashed often: the Fx hash (rustc's) is much cheaper than SipHash here, and
// nothing hashed comes from an adversary.
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use crate::ir::{NodeId, NodeKind, Program};

use super::error::EncodeError;
use super::model::{LinExpr, MilpModel, Origin, Sense, VarId, VarKind};
pub use super::options::{
    BeyondHorizon, BigMRange, EncodeOptions, Encoded, Encoding, LargeBigM, RequirementStats,
    RobustGoal, STRICT_MARGIN,
};
use super::source::TrajectorySource;

mod fold;
mod imply;
mod literal;
mod rows;
mod structure;

use literal::Lit;

/// Upper limit of the memo tables' initial capacity (entries), so that a long run does not
/// reserve memory for pairs it never visits.
const MAX_PRESIZE: usize = 1 << 14;

/// Encodes every requirement of `program`, evaluated at sample `opts.root_sample` (0 by
/// default) and, with `opts.carry_pending`, at its pending earlier samples, over `source`
/// into `model`.
pub fn encode(
    program: &Program,
    source: &dyn TrajectorySource,
    model: &mut MilpModel,
    opts: &EncodeOptions,
) -> Result<Encoded, EncodeError> {
    // Most (node, sample) pairs are visited: size the tables once instead of rehashing.
    let capacity = program
        .nodes
        .len()
        .saturating_mul(program.end as usize + 1)
        .min(MAX_PRESIZE);
    let mut enc = Encoder {
        program,
        source,
        model,
        opts: *opts,
        preds: HashMap::with_capacity_and_hasher(capacity / 2, Default::default()),
        folds: HashMap::with_capacity_and_hasher(capacity, Default::default()),
        choices: HashMap::with_capacity_and_hasher(capacity / 4, Default::default()),
        enforced: HashSet::with_capacity_and_hasher(capacity, Default::default()),
        rho: None,
        requirement: 0,
        big_m: None,
        warned: HashSet::default(),
        warnings: Vec::new(),
    };
    enc.run()
}

/// A (subformula, sample) pair, or one operand of a binary temporal operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Item {
    /// Node at an absolute sample.
    At(NodeId, u32),
    /// Of the until/release/since/trigger node evaluated at `at`, the disjunct or conjunct for
    /// the right operand at `t`.
    Term { node: NodeId, at: u32, t: u32 },
}

/// The folded value of an item: a constant robustness (`+inf` true, `-inf` false), or open
/// with bounds on its robustness.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fold {
    Const(f64),
    Open { lo: f64, hi: f64 },
}

/// What a predicate at a sample evaluates to.
#[derive(Clone, Debug)]
enum PredVal {
    Const(f64),
    Beyond,
    Expr(LinExpr, f64, f64),
}

/// An item's structure.
enum Shape {
    Pred(NodeId, u32),
    Const(f64),
    All(Vec<Item>),
    Any(Vec<Item>),
}

struct Encoder<'a> {
    program: &'a Program,
    source: &'a dyn TrajectorySource,
    model: &'a mut MilpModel,
    opts: EncodeOptions,
    preds: HashMap<(NodeId, u32), PredVal>,
    folds: HashMap<Item, Fold>,
    choices: HashMap<Item, Lit>,
    enforced: HashSet<Item>,
    rho: Option<VarId>,
    /// Index of the requirement being encoded (for names and provenance).
    requirement: usize,
    big_m: Option<BigMRange>,
    warned: HashSet<NodeId>,
    warnings: Vec<LargeBigM>,
}

impl Encoder<'_> {
    fn run(&mut self) -> Result<Encoded, EncodeError> {
        let program = self.program;
        let root = self.opts.root_sample;
        // Per requirement, the earlier instances still open (see `carry_pending`), and how
        // many the past already violated.
        let mut pending = Vec::with_capacity(program.requirements.len());
        for req in &program.requirements {
            let (mut open, mut lost) = (Vec::new(), 0);
            let future = program.node(req.node).map_or(0, |n| n.future);
            if self.opts.carry_pending {
                for sample in root.saturating_sub(future)..root {
                    match self.fold(Item::At(req.node, sample))? {
                        Fold::Const(c) if c == f64::NEG_INFINITY => lost += 1,
                        Fold::Const(_) => {}
                        Fold::Open { .. } => open.push(sample),
                    }
                }
            }
            pending.push((open, lost));
        }
        if let Encoding::Robust(goal) = self.opts.encoding {
            let mut hi = f64::INFINITY;
            for (req, (open, _)) in program.requirements.iter().zip(&pending) {
                for &sample in open.iter().chain(std::iter::once(&root)) {
                    let h = match self.fold(Item::At(req.node, sample))? {
                        // A false root gets its infeasible row; it must not make the bound
                        // `-inf`.
                        Fold::Const(c) if c == f64::NEG_INFINITY => continue,
                        Fold::Const(c) => c,
                        Fold::Open { hi, .. } => hi,
                    };
                    hi = hi.min(h);
                }
            }
            let lo = match goal {
                RobustGoal::Maximize => f64::NEG_INFINITY,
                RobustGoal::AtLeast(min) => min,
            };
            let rho = self
                .model
                .add_var("rho", VarKind::Continuous, lo, hi, Origin::default());
            if goal == RobustGoal::Maximize {
                self.model.set_sense(Sense::Maximize);
                self.model.add_objective_term(rho, 1.0);
            }
            self.rho = Some(rho);
        }
        let mut requirements = Vec::with_capacity(program.requirements.len());
        for (index, (req, (open, lost))) in program.requirements.iter().zip(pending).enumerate() {
            self.requirement = index;
            let (rows0, vars0) = (self.model.num_rows(), self.model.num_vars());
            let bins0 = self.model.num_integer_vars();
            for &sample in open.iter().chain(std::iter::once(&root)) {
                self.imply(&Lit::one(), Item::At(req.node, sample))?;
            }
            let binaries = self.model.num_integer_vars() - bins0;
            let nonzeros = self
                .model
                .rows()
                .get(rows0..)
                .map_or(0, |rows| rows.iter().map(|r| r.expr.len()).sum());
            requirements.push(RequirementStats {
                name: req.name.clone(),
                rows: self.model.num_rows() - rows0,
                nonzeros,
                binaries,
                continuous: self.model.num_vars() - vars0 - binaries,
                pending: open,
                lost,
            });
        }
        Ok(Encoded {
            rho: self.rho,
            requirements,
            big_m: self.big_m.take(),
            warnings: std::mem::take(&mut self.warnings),
            predicate_samples: self.preds.len(),
        })
    }

    fn node_kind(&self, node: NodeId) -> Option<&NodeKind> {
        self.program.node(node).map(|n| &n.kind)
    }
}
