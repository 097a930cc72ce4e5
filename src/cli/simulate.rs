//! `stlc simulate` (placeholder until its issue lands).

use std::io::Write;

use super::{CliError, Exit};

/// Arguments of `stlc simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `stlc simulate`.
pub fn run(_args: &Args, _out: &mut dyn Write) -> Result<Exit, CliError> {
    Err(super::not_yet("simulate"))
}
