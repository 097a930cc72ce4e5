//! `stlc explain [CODE]`: print what a lint does and why (lint code → its documentation).

use std::io::Write;

use super::{CliError, Exit};
use crate::check::lint;

/// Arguments of `stlc explain`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A lint code such as `stlc::lint::strict_inequality` (or just `strict_inequality`);
    /// without one, lists the lints.
    pub code: Option<String>,
}

/// Runs `stlc explain`.
pub fn run(args: &Args, out: &mut dyn Write) -> Result<Exit, CliError> {
    let io = |e: std::io::Error| CliError::usage(miette::miette!("cannot write: {e}"));
    match &args.code {
        None => {
            for (code, doc) in lint::LINTS {
                writeln!(out, "{code}\n    {}", summary(doc)).map_err(io)?;
            }
            Ok(Exit::Success)
        }
        Some(code) => match lint::explain(code) {
            Some(doc) => {
                let name = code.strip_prefix("stlc::lint::").unwrap_or(code);
                writeln!(out, "# stlc::lint::{name}\n\n{doc}").map_err(io)?;
                Ok(Exit::Success)
            }
            None => {
                let names = lint::LINTS
                    .iter()
                    .filter_map(|(c, _)| c.strip_prefix("stlc::lint::"));
                let short = code.strip_prefix("stlc::lint::").unwrap_or(code);
                let help = match crate::text::closest(short, names) {
                    Some(s) => format!("did you mean `stlc::lint::{s}`?"),
                    None => "run `stlc explain` for the list of lints".to_owned(),
                };
                Err(CliError::usage(miette::miette!(
                    help = help,
                    "`{code}` is not a lint code"
                )))
            }
        },
    }
}

/// The first sentence of a lint's "What it does" section, on one line: the doc wraps its
/// paragraphs, and the listing's one line per lint must not stop mid-sentence.
fn summary(doc: &str) -> String {
    let paragraph = doc
        .lines()
        .skip_while(|l| l.starts_with('#') || l.trim().is_empty())
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" ");
    match paragraph.find(". ") {
        Some(end) => paragraph.get(..=end).unwrap_or(&paragraph).to_owned(),
        None => paragraph,
    }
}

#[cfg(test)]
mod tests {
    use super::summary;

    #[test]
    fn summary_is_the_first_sentence_unwrapped() {
        let doc =
            "## What it does\nFlags this, which\nwraps. And more.\n\n## Why is this bad?\nNo.\n";
        assert_eq!(summary(doc), "Flags this, which wraps.");
        assert_eq!(summary("## What it does\nOne line\n"), "One line");
    }
}
