//! Loading spec files for the commands ([`crate::load_spec`]: its warnings printed once, its
//! errors a [`CliError`]), opening input files, the clap value parsers for `--param` and
//! `--allow`, and `--end` in samples.

use std::collections::HashSet;
use std::path::Path;
use std::sync::{LazyLock, Mutex};

use miette::Diagnostic;
use thiserror::Error;

use super::CliError;
use crate::SpecError;
use crate::check::CheckOptions;
use crate::span::Source;

pub use crate::spec::{LoadedSpec, ReadFailed};

/// Tolerance, relative to the sample count, within which `--end` counts as a whole number of
/// samples (time literals such as `20 min` at `period 60 s` divide exactly up to rounding).
const END_SAMPLE_TOLERANCE: f64 = 1e-9;

/// A path that names a directory, a device or a pipe where a file is expected.
#[derive(Debug, Error, Diagnostic)]
#[error("`{path}` is not a regular file ({kind})")]
#[diagnostic(code(stlc::io::not_a_file), help("give the path of a file"))]
pub struct NotAFile {
    /// The path.
    pub path: String,
    /// What it is instead, e.g. `a directory`.
    pub kind: &'static str,
}

/// Opens an input file for reading: a missing or unreadable path is [`ReadFailed`], a
/// directory or a device is [`NotAFile`]; both exit 2.
pub fn open_regular_file(path: &Path) -> Result<std::fs::File, CliError> {
    let shown = || path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| {
        CliError::usage(ReadFailed {
            path: shown(),
            source,
        })
    })?;
    let meta = file.metadata().map_err(|source| {
        CliError::usage(ReadFailed {
            path: shown(),
            source,
        })
    })?;
    if meta.is_file() {
        Ok(file)
    } else {
        let kind = if meta.is_dir() {
            "a directory"
        } else {
            "not a regular file"
        };
        Err(CliError::usage(NotAFile {
            path: shown(),
            kind,
        }))
    }
}

/// A file that could not be written.
#[derive(Debug, Error, Diagnostic)]
#[error("cannot write `{path}`")]
#[diagnostic(
    code(stlc::io::write_failed),
    help("check that the directory exists and is writable, and that the disk has space")
)]
pub struct WriteFailed {
    /// The path.
    pub path: String,
    /// The I/O error.
    #[source]
    pub source: std::io::Error,
}

/// Warning blocks this process has printed. A command that loads one spec several times (the
/// sweep loads it once per grid value) prints its warnings once.
static PRINTED: LazyLock<Mutex<HashSet<String>>> = LazyLock::new(Mutex::default);

/// Prints `diags` to stderr unless this process printed the same rendering before.
fn eprint_once(diags: &crate::diag::Diagnostics, source: &Source) {
    if diags.is_empty() {
        return;
    }
    let rendered = diags.render_with(
        source,
        &miette::GraphicalReportHandler::new().with_wrap_lines(false),
    );
    // A poisoned lock only means another thread panicked while printing: print anyway.
    let first = PRINTED
        .lock()
        .map_or(true, |mut printed| printed.insert(rendered.clone()));
    if first {
        eprint!("{rendered}");
    }
}

/// Prints what a controller built for the spec in `source` cannot promise (a requirement
/// looking past the prediction horizon) to stderr, rendered at the requirement, once.
pub(crate) fn eprint_controller_warnings(mpc: &crate::mpc::Mpc, source: &Source) {
    let mut diags = crate::diag::Diagnostics::new();
    for w in mpc.warnings() {
        diags.warning(w.clone());
    }
    eprint_once(&diags, source);
}

/// A [`SpecError`] as a [`CliError`]: a file that cannot be read exits 2, a spec with
/// errors 1.
pub fn spec_error(e: SpecError) -> CliError {
    match e {
        SpecError::Read(e) => CliError::usage(e),
        invalid @ SpecError::Invalid { .. } => CliError::input(invalid.report()),
    }
}

/// Loads a spec file ([`crate::load_spec`]): warnings are printed to stderr once, errors
/// become a [`CliError`] ([`spec_error`]).
pub fn load_spec(path: &Path, opts: &CheckOptions) -> Result<LoadedSpec, CliError> {
    let loaded = crate::load_spec(path, opts).map_err(spec_error)?;
    eprint_once(&loaded.warnings, &loaded.source);
    Ok(loaded)
}

/// Parses a lint name for `--allow` (`strict_inequality` or `stlc::lint::strict_inequality`).
pub fn parse_lint_allow(text: &str) -> Result<&'static str, String> {
    crate::check::allow::lint_name(text).ok_or_else(|| {
        format!(
            "`{text}` is not a lint; {}",
            crate::check::allow::unknown_lint_help(text)
        )
    })
}

/// Parses `NAME=VALUE` (the value a number in the param's declared unit).
pub fn parse_param_override(text: &str) -> Result<(String, f64), String> {
    let (name, value) = text
        .split_once('=')
        .ok_or_else(|| format!("`{text}` is not `NAME=VALUE`, e.g. `t_start=300`"))?;
    let name = name.trim();
    let valid_name = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid_name {
        return Err(format!("`{name}` is not a param name"));
    }
    let value: f64 = value.trim().parse().map_err(|_| {
        format!(
            "`{}` is not a number (the value is in the param's declared unit)",
            value.trim()
        )
    })?;
    if !value.is_finite() {
        return Err(format!("`{}` is not a finite number", text));
    }
    Ok((name.to_owned(), value))
}

/// The last sample of a run of `end_s` seconds (`--end`) at `period_s`: `end_s / period_s`,
/// rounded when it is a whole number up to float rounding, else floored. Every command that
/// takes `--end` counts samples with this one function, so they agree on the edge cases.
pub fn end_sample(end_s: f64, period_s: f64) -> u32 {
    let samples = end_s / period_s;
    let nearest = samples.round();
    let whole = if (samples - nearest).abs() <= END_SAMPLE_TOLERANCE * nearest.max(1.0) {
        nearest
    } else {
        samples.floor()
    };
    // `as` saturates: a run longer than `u32::MAX` samples is clamped.
    whole.max(0.0) as u32
}

#[cfg(test)]
mod tests {
    use super::{end_sample, parse_param_override};

    #[test]
    fn end_samples_round_only_float_noise() {
        assert_eq!(end_sample(1200.0, 60.0), 20);
        // 0.3 / 0.1 = 2.9999999999999996: a whole number up to rounding.
        assert_eq!(end_sample(0.3, 0.1), 3);
        assert_eq!(end_sample(90.0, 60.0), 1);
        assert_eq!(end_sample(59.0, 60.0), 0);
        assert_eq!(end_sample(1e300, 1e-300), u32::MAX);
    }

    #[test]
    fn param_overrides() {
        assert_eq!(
            parse_param_override("t_start=300"),
            Ok(("t_start".to_owned(), 300.0))
        );
        assert_eq!(
            parse_param_override(" k = -1.5e2 "),
            Ok(("k".to_owned(), -150.0))
        );
        assert!(parse_param_override("t_start").is_err());
        assert!(parse_param_override("1x=2").is_err());
        assert!(parse_param_override("x=abc").is_err());
        assert!(parse_param_override("x=1e999").is_err());
    }
}
