//! The errors of model files and model construction: what, which file, which key or line.

use miette::{Diagnostic, NamedSource, SourceSpan};
use thiserror::Error;

/// A syntax or type error of a model, predictor or config file, with the position in the
/// text (the file is shown with the position labelled).
#[derive(Debug, Error)]
#[error("{}", .0.message)]
pub struct FileSyntaxError(Box<SyntaxInner>);

#[derive(Debug)]
struct SyntaxInner {
    message: String,
    line: Option<usize>,
    column: Option<usize>,
    src: NamedSource<String>,
    at: Option<SourceSpan>,
}

impl Diagnostic for FileSyntaxError {
    fn code<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        Some(Box::new("stlc::model::syntax"))
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.0.src)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        let at = self.0.at?;
        let label = match (self.0.line, self.0.column) {
            (Some(l), Some(c)) => format!("line {l}, column {c}"),
            _ => "here".to_owned(),
        };
        Some(Box::new(std::iter::once(
            miette::LabeledSpan::new_with_span(Some(label), at),
        )))
    }
}

impl FileSyntaxError {
    /// The parser's message (names the key for a missing or mistyped field).
    pub fn message(&self) -> &str {
        &self.0.message
    }

    /// 1-based line, if the parser gave a position.
    pub fn line(&self) -> Option<usize> {
        self.0.line
    }

    /// 1-based column, if the parser gave a position.
    pub fn column(&self) -> Option<usize> {
        self.0.column
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset.min(text.len())).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

impl FileSyntaxError {
    /// From a TOML error (its span gives the line and column).
    pub(crate) fn toml(origin: &str, text: &str, e: toml::de::Error) -> Self {
        let span = e.span();
        let (line, column) = span
            .as_ref()
            .map(|s| line_col(text, s.start))
            .map_or((None, None), |(l, c)| (Some(l), Some(c)));
        FileSyntaxError(Box::new(SyntaxInner {
            message: e.message().trim().to_owned(),
            line,
            column,
            src: NamedSource::new(origin, text.to_owned()),
            at: span.map(|s| SourceSpan::new(s.start.into(), s.end.saturating_sub(s.start))),
        }))
    }

    /// From a JSON error (which has a line and column, 1-based; line 0 when unknown).
    pub(crate) fn json(origin: &str, text: &str, e: serde_json::Error) -> Self {
        let (line, column) = (e.line(), e.column());
        let known = line > 0;
        let offset = known.then(|| {
            text.split_inclusive('\n')
                .take(line - 1)
                .map(str::len)
                .sum::<usize>()
                + column.saturating_sub(1)
        });
        // serde_json's Display appends " at line L column C"; the label shows it instead.
        let full = e.to_string();
        let message = full
            .rsplit_once(" at line ")
            .map_or(full.as_str(), |(m, _)| m)
            .to_owned();
        FileSyntaxError(Box::new(SyntaxInner {
            message,
            line: known.then_some(line),
            column: known.then_some(column),
            src: NamedSource::new(origin, text.to_owned()),
            at: offset.map(|o| SourceSpan::new(o.min(text.len()).into(), 0)),
        }))
    }
}

/// Everything that can be wrong with a model file or a model built in code.
#[derive(Debug, Error, Diagnostic)]
pub enum ModelError {
    /// The file could not be read, or is not text.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Text(#[from] crate::diag::TextFileError),

    /// The file could not be read (missing, a directory, no permission).
    #[error("cannot read model file `{path}`")]
    #[diagnostic(code(stlc::model::io))]
    Io {
        /// The path.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// Not valid TOML or JSON, a missing key, or a value of the wrong type.
    #[error("invalid model file `{path}`")]
    #[diagnostic(
        code(stlc::model::parse),
        help("see docs/model.md for the keys of a model file")
    )]
    Syntax {
        /// The path.
        path: String,
        /// The parser's error with its position.
        #[source]
        #[diagnostic_source]
        error: FileSyntaxError,
    },

    /// No state matrix, in either spelling (a missing key, as [`ModelError::Syntax`] reports
    /// the others, under its code).
    #[error("invalid model file `{path}`: missing field `a` (or `A` under `[matrices]`)")]
    #[diagnostic(
        code(stlc::model::parse),
        help("see docs/model.md for the keys of a model file")
    )]
    MissingStateMatrix {
        /// The path.
        path: String,
    },

    /// Another schema or version.
    #[error("`{path}` is schema `{schema}` version {version}, expected `stlc.model` version 1")]
    #[diagnostic(code(stlc::model::schema))]
    Schema {
        /// The path.
        path: String,
        /// The schema found.
        schema: String,
        /// The version found.
        version: u32,
    },

    /// A matrix or vector of the wrong size.
    #[error("`{key}` in `{path}` has {found}, expected {expected}")]
    #[diagnostic(
        code(stlc::model::shape),
        help(
            "A is n x n, B n x m, E n x p, f n, C q x n, D q x m, g q (n states, m inputs, p disturbances, q outputs)"
        )
    )]
    Shape {
        /// The path.
        path: String,
        /// The key (with a row index where one row is wrong).
        key: String,
        /// What the signal lists require.
        expected: String,
        /// What the file has.
        found: String,
    },

    /// A NaN or infinite entry.
    #[error("`{key}` in `{path}` is {value}, not a finite number")]
    #[diagnostic(code(stlc::model::non_finite))]
    NonFinite {
        /// The path.
        path: String,
        /// The entry, e.g. `a[1][0]`.
        key: String,
        /// The value.
        value: f64,
    },

    /// Matrices given both as top-level keys (`a = ...`) and in `[matrices]` (`A = ...`).
    #[error("`{path}` gives its matrices twice: `{key}` at the top level and a `[matrices]` table")]
    #[diagnostic(
        code(stlc::model::two_spellings),
        help(
            "write every matrix one way: `a, b, e, c, d` at the top level, or `A, B, E, C, D` under `[matrices]`"
        )
    )]
    TwoSpellings {
        /// The path.
        path: String,
        /// The first top-level key found.
        key: String,
    },

    /// A matrix entry so large that a prediction over a horizon overflows.
    #[error("`{key}` in `{path}` is {value:e}, beyond the largest entry allowed ({limit:e})")]
    #[diagnostic(
        code(stlc::model::entry_too_large),
        help(
            "check the units of the matrices; entries this large overflow the condensed prediction"
        )
    )]
    EntryTooLarge {
        /// The path.
        path: String,
        /// The entry, e.g. `a[1][0]`.
        key: String,
        /// The value.
        value: f64,
        /// [`crate::model::MAX_ENTRY_MAGNITUDE`].
        limit: f64,
    },

    /// A signal in a unit the unit table cannot read.
    #[error("`{key}` in `{path}` is in `{unit}`, which is not a known unit")]
    #[diagnostic(code(stlc::model::unknown_unit))]
    UnknownUnit {
        /// The path.
        path: String,
        /// The signal, e.g. `states[1]`.
        key: String,
        /// The unit as written.
        unit: String,
        /// The known units, and the closest one.
        #[help]
        help: String,
    },

    /// A sampling period that is not a positive number.
    #[error("the sampling period of `{path}` is {period_s} s; it must be positive")]
    #[diagnostic(code(stlc::model::period))]
    Period {
        /// The path.
        path: String,
        /// The value.
        period_s: f64,
    },

    /// Two inputs (or states, outputs, disturbances) with the same name.
    #[error("`{key}` in `{path}` repeats the name `{name}`")]
    #[diagnostic(code(stlc::model::duplicate_name))]
    DuplicateName {
        /// The path.
        path: String,
        /// The key, e.g. `states[2]`.
        key: String,
        /// The name.
        name: String,
    },

    /// The zero-order hold of a continuous-time model overflowed.
    #[error("sampling the continuous-time model `{path}` every {period_s} s overflows")]
    #[diagnostic(
        code(stlc::model::discretization),
        help("check the units of A (per second) and the period")
    )]
    Discretization {
        /// The path.
        path: String,
        /// The period.
        period_s: f64,
    },
}

impl ModelError {
    /// The error with `path` naming the model (for models built in code from a file's data).
    pub(crate) fn with_path(mut self, name: &str) -> Self {
        match &mut self {
            ModelError::Io { path, .. }
            | ModelError::Syntax { path, .. }
            | ModelError::Schema { path, .. }
            | ModelError::Shape { path, .. }
            | ModelError::NonFinite { path, .. }
            | ModelError::EntryTooLarge { path, .. }
            | ModelError::TwoSpellings { path, .. }
            | ModelError::MissingStateMatrix { path, .. }
            | ModelError::UnknownUnit { path, .. }
            | ModelError::Period { path, .. }
            | ModelError::DuplicateName { path, .. }
            | ModelError::Discretization { path, .. } => *path = name.to_owned(),
            // Only a file is read as text, and it is named by its own path.
            ModelError::Text(_) => {}
        }
        self
    }

    /// Whether the file could not be read at all (exit code 2), rather than read and rejected.
    pub fn is_io(&self) -> bool {
        match self {
            ModelError::Io { .. } => true,
            ModelError::Text(e) => e.is_io(),
            _ => false,
        }
    }
}
