//! `stlc check` (placeholder until its issue lands).

use std::io::Write;

use super::{CliError, Exit};

/// Arguments of `stlc check`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `stlc check`.
pub fn run(_args: &Args, _out: &mut dyn Write) -> Result<Exit, CliError> {
    Err(super::not_yet("check"))
}
