//! `stlc fmt FILE... [--write | --check]`: print spec files in canonical form (paths →
//! formatted text on stdout, rewritten files, or exit code 1 for unformatted files).

use std::io::Write;
use std::path::PathBuf;

use super::spec_file::WriteFailed;
use super::{CliError, Exit};
use crate::diag::Diagnostics;
use crate::syntax;

/// Arguments of `stlc fmt`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spec files to format.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Rewrite the files in place.
    #[arg(long, conflicts_with = "check")]
    pub write: bool,
    /// Print nothing but the names of files that are not formatted; exit 1 if there are any.
    #[arg(long)]
    pub check: bool,
}

/// The canonical form of a source text, or its syntax errors.
pub fn format_source(src: &crate::span::Source) -> Result<String, Diagnostics> {
    let parsed = syntax::parse(src);
    if parsed.errors.is_empty() {
        Ok(syntax::print::format(&src.text, &parsed))
    } else {
        let mut diags = Diagnostics::new();
        for e in parsed.errors {
            diags.error(e);
        }
        Err(diags)
    }
}

/// The formatted text with the line endings of the original: a file written with CRLF keeps
/// CRLF (the printer itself writes `\n`).
pub(crate) fn with_line_endings_of(original: &str, formatted: String) -> String {
    if original.contains("\r\n") {
        formatted.replace("\r\n", "\n").replace('\n', "\r\n")
    } else {
        formatted
    }
}

/// Runs `stlc fmt`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let mut status = Exit::Success;
    for path in &args.files {
        let name = path.display().to_string();
        let (src, utf8) = crate::spec::read_source(path).map_err(CliError::usage)?;
        if let Some(e) = utf8 {
            let mut d = Diagnostics::new();
            d.error(e);
            return Err(CliError::input(d.into_report(&src)));
        }
        let formatted = format_source(&src).map_err(|d| CliError::input(d.into_report(&src)))?;
        let formatted = with_line_endings_of(&src.text, formatted);
        let io = |source: std::io::Error| {
            CliError::usage(WriteFailed {
                path: "standard output".to_owned(),
                source,
            })
        };
        if args.check {
            if formatted != *src.text {
                writeln!(out, "would reformat `{name}`").map_err(io)?;
                status = Exit::Failure;
            }
        } else if args.write {
            if formatted != *src.text {
                std::fs::write(path, formatted.as_bytes()).map_err(|source| {
                    CliError::usage(WriteFailed {
                        path: name.clone(),
                        source,
                    })
                })?;
            }
        } else {
            out.write_all(formatted.as_bytes()).map_err(io)?;
        }
    }
    Ok(status)
}
