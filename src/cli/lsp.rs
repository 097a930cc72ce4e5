//! `stlc lsp`: the language server over standard input and output (LSP messages in, the
//! checker's diagnostics and answers out; exit code 0 after `shutdown` and `exit`, 2 when the
//! transport fails).

use super::spec_file::{parse_lint_allow, parse_param_override};
use super::{CliError, Exit};
use crate::check::CheckOptions;

/// Arguments of `stlc lsp`: the options every open document is checked with, as for
/// `stlc check`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Override a param: `--param t_start=300` (value in the param's declared unit).
    #[arg(long = "param", value_name = "NAME=VALUE", value_parser = parse_param_override)]
    pub params: Vec<(String, f64)>,
    /// Allow a lint in every document: `--allow strict_inequality` (repeatable).
    #[arg(long = "allow", value_name = "LINT", value_parser = parse_lint_allow)]
    pub allow: Vec<&'static str>,
    /// Length of the run, for the horizon lint (`--end 20min`).
    #[arg(long, value_name = "TIME", value_parser = crate::syntax::parse_time_literal)]
    pub end: Option<f64>,
}

/// Runs `stlc lsp` until the client shuts it down. It owns standard input and output, so it
/// takes no writer: the binary must not hold a lock on stdout while it runs.
pub fn run(args: &Args) -> Result<Exit, CliError> {
    let options = CheckOptions {
        params: args.params.clone(),
        allow: args.allow.clone(),
        end_s: args.end,
    };
    crate::lsp::serve_stdio(options).map_err(CliError::usage)?;
    Ok(Exit::Success)
}
