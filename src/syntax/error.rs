//! The errors of the `syntax` pass (source text → AST).

use miette::Diagnostic;
use thiserror::Error;

use crate::span::Span;

/// An error found while reading or parsing a spec file.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
pub enum SyntaxError {
    /// See [`UnexpectedToken`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnexpectedToken(#[from] UnexpectedToken),
    /// See [`TooDeeplyNested`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    TooDeeplyNested(#[from] TooDeeplyNested),
    /// See [`NumberOutOfRange`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    NumberOutOfRange(#[from] NumberOutOfRange),
    /// See [`UnterminatedComment`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnterminatedComment(#[from] UnterminatedComment),
    /// See [`InvalidUtf8`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    InvalidUtf8(#[from] InvalidUtf8),
    /// See [`FileTooLarge`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    FileTooLarge(#[from] FileTooLarge),
    /// See [`ParserLimit`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    ParserLimit(#[from] ParserLimit),
    /// See [`NameTooLong`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    NameTooLong(#[from] NameTooLong),
}

/// A name or unit symbol of a million characters: refused here so that no later message
/// echoes it whole.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("{what} of {len} bytes is longer than the limit of {limit}")]
#[diagnostic(
    code(stlc::syntax::name_too_long),
    help("choose a shorter {what_short}")
)]
pub struct NameTooLong {
    /// "a name" or "a unit".
    pub what: &'static str,
    /// "name" or "unit symbol".
    pub what_short: &'static str,
    /// Its length in bytes.
    pub len: usize,
    /// [`crate::syntax::MAX_NAME_BYTES`].
    pub limit: usize,
    /// Where.
    #[label("this {what_short}")]
    pub at: Span,
}

/// `spec s = always[0 s, 1 s] (x > );`: the parser expected something else here.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("expected {expected}, found {found}")]
#[diagnostic(code(stlc::syntax::unexpected_token))]
pub struct UnexpectedToken {
    /// What would have been accepted, e.g. "`;` or an operator".
    pub expected: String,
    /// What is there, e.g. "`let`" or "end of file".
    pub found: String,
    /// Where.
    #[label("unexpected here")]
    pub at: Span,
    /// How to fix it, when the mistake is a common one.
    #[help]
    pub help: Option<String>,
}

/// `spec s = ((((((...x > 1...))))));` nested deeper than the parser allows.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("expression nested too deeply (the limit is {limit} levels)")]
#[diagnostic(
    code(stlc::syntax::too_deeply_nested),
    help("split the expression into `let` declarations")
)]
pub struct TooDeeplyNested {
    /// The nesting limit.
    pub limit: usize,
    /// Where the limit was exceeded.
    #[label("this level is too deep")]
    pub at: Span,
}

/// `period 1e999 s;`: a number that does not fit a 64-bit float.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("number `{text}` is out of range")]
#[diagnostic(
    code(stlc::syntax::number_out_of_range),
    help("numbers must be finite 64-bit floats (at most about 1.8e308)")
)]
pub struct NumberOutOfRange {
    /// The number as written.
    pub text: String,
    /// Where.
    #[label("too large")]
    pub at: Span,
}

/// `/* never closed`: a block comment without `*/`.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("unterminated block comment")]
#[diagnostic(
    code(stlc::syntax::unterminated_comment),
    help("close the comment with `*/`")
)]
pub struct UnterminatedComment {
    /// The `/*`.
    #[label("comment starts here")]
    pub at: Span,
}

/// A file that is not valid UTF-8 (for example Latin-1 `°`).
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("the file is not valid UTF-8")]
#[diagnostic(
    code(stlc::syntax::invalid_utf8),
    help("save the file as UTF-8 (the invalid bytes are shown as `\u{FFFD}`)")
)]
pub struct InvalidUtf8 {
    /// The first invalid byte sequence (after replacement).
    #[label("invalid byte here")]
    pub at: Span,
}

/// A file larger than the 4 GiB that spans can address.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("the file is too large ({bytes} bytes; the limit is 4 GiB)")]
#[diagnostic(
    code(stlc::syntax::file_too_large),
    help("split the specification into several files")
)]
pub struct FileTooLarge {
    /// Size of the file.
    pub bytes: usize,
}

/// The parser ran out of its stack or call budget on this declaration.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error("the parser gave up on this declaration: {reason}")]
#[diagnostic(
    code(stlc::syntax::parser_limit),
    help("simplify the declaration, for example with `let`s")
)]
pub struct ParserLimit {
    /// The parser's reason.
    pub reason: String,
    /// The declaration.
    #[label("in this declaration")]
    pub at: Span,
}

/// Why a command-line time such as `--end 1200s` was rejected.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum TimeLiteralError {
    /// Not a number followed by a unit.
    #[error("`{0}` is not a time; write a number and a unit, e.g. `1200 s` or `20 min`")]
    Syntax(String),
    /// A number without a unit: seconds or samples would be a guess.
    #[error(
        "`{0}` has no unit; write `{0} s` for seconds (time flags take a unit, as times in a spec do)"
    )]
    NoUnit(String),
    /// The unit is not a time unit.
    #[error("`{0}` is not a time unit; use `ms`, `s`, `min` or `h`")]
    NotTime(String),
    /// The number overflowed or is negative.
    #[error("`{0}` is out of range; times must be finite and non-negative")]
    OutOfRange(String),
}
