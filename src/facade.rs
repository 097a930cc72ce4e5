//! The library's front door: a spec file or text → a checked [`Spec`] in one call (the
//! re-exports in the crate root are the rest).

use std::path::Path;

use miette::Diagnostic;
use thiserror::Error;

use crate::check::{self, CheckOptions};
use crate::diag::Diagnostics;
use crate::hir::Spec;
use crate::span::Source;

/// Why a spec could not be checked.
#[derive(Debug, Error, Diagnostic)]
pub enum SpecError {
    /// The file could not be read.
    #[error("cannot read `{path}`")]
    #[diagnostic(
        code(stlc::io::read_failed),
        help("check the path and its permissions")
    )]
    Io {
        /// The path.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// The spec has errors ([`SpecError::report`] renders them against the source).
    #[error("`{}` has {} error(s)", source_text.name, diagnostics.error_count())]
    #[diagnostic(code(stlc::check::invalid))]
    Invalid {
        /// The source.
        source_text: Source,
        /// The diagnostics, errors and warnings.
        diagnostics: Diagnostics,
    },
}

impl SpecError {
    /// The diagnostics as one report with the source attached (for `miette` printing).
    pub fn report(self) -> miette::Report {
        match self {
            SpecError::Invalid {
                source_text,
                diagnostics,
            } => diagnostics.into_report(&source_text),
            other => miette::Report::new(other),
        }
    }
}

/// Checks the spec in `path` (UTF-8) with `opts`.
pub fn check_file(path: impl AsRef<Path>, opts: &CheckOptions) -> Result<Spec, SpecError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| SpecError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let (source, utf8) = crate::syntax::decode(&path.display().to_string(), bytes);
    if let Some(e) = utf8 {
        let mut diagnostics = Diagnostics::new();
        diagnostics.error(e);
        return Err(SpecError::Invalid {
            source_text: source,
            diagnostics,
        });
    }
    checked(source, opts)
}

/// Checks spec text; `name` names it in diagnostics.
pub fn check_str(name: &str, text: &str, opts: &CheckOptions) -> Result<Spec, SpecError> {
    checked(Source::new(name, text), opts)
}

fn checked(source: Source, opts: &CheckOptions) -> Result<Spec, SpecError> {
    let checked = check::check_source(&source, opts);
    match checked.spec {
        Some(spec) => Ok(spec),
        None => Err(SpecError::Invalid {
            source_text: source,
            diagnostics: checked.diagnostics,
        }),
    }
}
