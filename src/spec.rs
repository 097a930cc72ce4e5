//! Loading a spec: a file or text → a checked [`LoadedSpec`] (source, HIR and warnings) or a
//! [`SpecError`]. The one loader of the library, the CLI and the Python binding: a file is
//! read once, decoded once ([`crate::syntax::decode`]: an invalid UTF-8 byte is the
//! diagnostic `stlc::syntax::invalid_utf8` at its offset, and the rest is still checked, so
//! one run shows every error), parsed and checked with [`CheckOptions`].

use std::path::Path;

use miette::Diagnostic;
use thiserror::Error;

use crate::check::{self, CheckOptions};
use crate::diag::Diagnostics;
use crate::hir::Spec;
use crate::span::Source;
use crate::syntax::SyntaxError;

/// A spec that checked without errors.
#[derive(Clone, Debug)]
pub struct LoadedSpec {
    /// The text as decoded (for rendering later diagnostics against it).
    pub source: Source,
    /// The checked spec.
    pub spec: Spec,
    /// The warnings of the check (lints), sorted by position; empty when there are none.
    pub warnings: Diagnostics,
}

/// A file that could not be read.
#[derive(Debug, Error, Diagnostic)]
#[error("cannot read `{path}`")]
#[diagnostic(
    code(stlc::io::read_failed),
    help("check the path and its permissions")
)]
pub struct ReadFailed {
    /// The path.
    pub path: String,
    /// The operating system's error.
    #[source]
    pub source: std::io::Error,
}

/// Why a spec could not be loaded.
#[derive(Debug, Error, Diagnostic)]
pub enum SpecError {
    /// The file could not be read.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Read(#[from] ReadFailed),

    /// The spec has errors ([`SpecError::report`] renders them against the source).
    #[error("`{}` has {} error(s)", source_text.name, diagnostics.error_count())]
    #[diagnostic(code(stlc::check::invalid))]
    Invalid {
        /// The source.
        source_text: Source,
        /// Every diagnostic, errors and warnings, sorted by position.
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

/// Reads, decodes and checks the spec file `path` with `opts`; the file's name in
/// diagnostics is `path` as given.
pub fn load_spec(path: impl AsRef<Path>, opts: &CheckOptions) -> Result<LoadedSpec, SpecError> {
    let (source, utf8) = read_source(path.as_ref())?;
    let mut checked = check::check_source(&source, opts);
    if let Some(e) = utf8 {
        // First (the sort is stable), so that it precedes the syntax errors its replacement
        // character causes at the same offset.
        let mut diagnostics = Diagnostics::new();
        diagnostics.error(e);
        diagnostics.extend(checked.diagnostics);
        diagnostics.sort();
        checked.diagnostics = diagnostics;
        checked.spec = None;
    }
    loaded(source, checked)
}

/// Reads and decodes the spec file `path`, named `path` as given: its text (an invalid UTF-8
/// byte replaced by U+FFFD) and the diagnostic `stlc::syntax::invalid_utf8` of the first such
/// byte. The one place a spec file's bytes become text, for [`load_spec`] and for `stlc fmt`
/// (which parses without checking), so both read the same file the same way.
pub(crate) fn read_source(path: &Path) -> Result<(Source, Option<SyntaxError>), ReadFailed> {
    let bytes = std::fs::read(path).map_err(|source| ReadFailed {
        path: path.display().to_string(),
        source,
    })?;
    Ok(crate::syntax::decode(&path.display().to_string(), bytes))
}

/// Checks spec text with `opts`; `name` names it in diagnostics.
pub fn load_str(name: &str, text: &str, opts: &CheckOptions) -> Result<LoadedSpec, SpecError> {
    let source = Source::new(name, text);
    let checked = check::check_source(&source, opts);
    loaded(source, checked)
}

/// [`load_spec`], the checked spec only (warnings dropped).
pub fn check_file(path: impl AsRef<Path>, opts: &CheckOptions) -> Result<Spec, SpecError> {
    load_spec(path, opts).map(|l| l.spec)
}

/// [`load_str`], the checked spec only (warnings dropped).
pub fn check_str(name: &str, text: &str, opts: &CheckOptions) -> Result<Spec, SpecError> {
    load_str(name, text, opts).map(|l| l.spec)
}

fn loaded(source: Source, checked: check::Checked) -> Result<LoadedSpec, SpecError> {
    match checked.spec {
        Some(spec) => Ok(LoadedSpec {
            source,
            spec,
            warnings: checked.diagnostics,
        }),
        None => Err(SpecError::Invalid {
            source_text: source,
            diagnostics: checked.diagnostics,
        }),
    }
}
