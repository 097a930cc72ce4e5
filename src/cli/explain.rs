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
                let summary = doc.lines().nth(1).unwrap_or("");
                writeln!(out, "{code}\n    {summary}").map_err(io)?;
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
                let help = match crate::check::suggest::closest(short, names) {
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
