//! The open-loop pipeline of `stlc compile`: [`hir::Spec`] → [`Compiled`] (lowered program,
//! free signal columns for samples `0 ..= horizon`, encoded model).

use miette::Diagnostic;
use thiserror::Error;

use crate::hir;
use crate::ir::{self, LowerError, LowerOptions, Program};

use super::encode::{EncodeOptions, Encoded, encode};
use super::error::EncodeError;
use super::model::MilpModel;
use super::source::{FreeColumns, History};

/// Options of [`compile`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompileOptions {
    /// Columns exist for samples `0 ..= horizon`.
    pub horizon: u32,
    /// The last sample of the run (`end`); `None`: the horizon.
    pub end: Option<u32>,
    /// Encoding and beyond-horizon policy.
    pub encode: EncodeOptions,
}

/// A compiled spec.
#[derive(Clone, Debug)]
pub struct Compiled {
    /// The lowered spec.
    pub program: Program,
    /// The free signal columns.
    pub columns: FreeColumns,
    /// The model.
    pub model: MilpModel,
    /// What the encoder added.
    pub encoded: Encoded,
}

/// Why [`compile`] failed.
#[derive(Debug, Error, Diagnostic, Clone, PartialEq)]
pub enum CompileError {
    /// Lowering failed.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Lower(#[from] LowerError),
    /// Encoding failed.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Encode(#[from] EncodeError),
    /// More samples than a model may have (the horizon or the end).
    #[error("the {what} reaches sample {samples}, more than the {max} a model may have")]
    #[diagnostic(
        code(stlc::compile::too_long),
        help("give a shorter horizon or end (at most {max} samples, `MAX_COMPILE_SAMPLES`)")
    )]
    TooLong {
        /// `horizon` or `end`.
        what: &'static str,
        /// The sample asked for.
        samples: u32,
        /// [`MAX_COMPILE_SAMPLES`].
        max: u32,
    },
}

/// The most samples a compiled model may have columns or rows for. The model has columns for
/// every sample up to the horizon and rows for every sample up to `end`, so its memory grows
/// linearly with them; past this (a week of 6 s samples, beyond any model HiGHS would solve
/// in an MPC step) a request would end in an allocation failure, an abort, not an error.
pub const MAX_COMPILE_SAMPLES: u32 = 100_000;

/// Lowers `spec`, creates one free column per used signal and sample `0 ..= horizon`, and
/// encodes every requirement at sample 0.
pub fn compile(spec: &hir::Spec, opts: &CompileOptions) -> Result<Compiled, CompileError> {
    let end = opts.end.unwrap_or(opts.horizon);
    for (what, samples) in [("horizon", opts.horizon), ("end", end)] {
        if samples > MAX_COMPILE_SAMPLES {
            return Err(CompileError::TooLong {
                what,
                samples,
                max: MAX_COMPILE_SAMPLES,
            });
        }
    }
    let program = ir::lower(spec, &LowerOptions { end })?;
    let mut model = MilpModel::new();
    let columns = FreeColumns::new(&mut model, &program, 0, opts.horizon, History::new());
    let encoded = encode(&program, &columns, &mut model, &opts.encode)?;
    Ok(Compiled {
        program,
        columns,
        model,
        encoded,
    })
}
