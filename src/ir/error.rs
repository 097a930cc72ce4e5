//! The error of the IR pass.

use miette::Diagnostic;
use thiserror::Error;

/// Why a spec could not be lowered. `check` guarantees well-formed HIR, so this only reports
/// HIR built by hand with out-of-order or dangling formula ids.
#[derive(Debug, Error, Diagnostic, Clone, PartialEq, Eq)]
pub enum LowerError {
    /// A formula id that is not in the arena or does not precede its parent.
    #[error("formula id `{formula}` is not in the arena or does not precede its parent")]
    #[diagnostic(
        code(stlc::lower::dangling_formula),
        help("build the spec with `check`; hand-built arenas must list children first")
    )]
    DanglingFormula {
        /// The offending id.
        formula: u32,
    },
}
