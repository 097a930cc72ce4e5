//! `stlc sweep` (placeholder until its issue lands).

use std::io::Write;

use super::{CliError, Exit};

/// Arguments of `stlc sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `stlc sweep`.
pub fn run(_args: &Args, _out: &mut dyn Write) -> Result<Exit, CliError> {
    Err(super::not_yet("sweep"))
}
